"""The one exception family of pushplan."""


class PushplanError(Exception):
    """Bad input or an impossible request; the message names the problem in one line."""


class InvalidSetting(PushplanError):
    """A setting out of range: `key` names it as in a problem file (`planner.push_speed`), `text` says what is wrong.

    Whoever knows how the user gave the setting (a flag, a file) can name it so with `named`.
    """

    def __init__(self, key: str, text: str) -> None:
        super().__init__(f"{key} {text}")
        self.key = key
        self.text = text

    def named(self, name: str) -> PushplanError:
        """The same error, naming the setting as `name` (e.g. the flag `--speed`)."""
        return PushplanError(f"{name} {self.text}")


def short(value: object, limit: int = 60) -> str:
    """`repr(value)` cut to `limit` characters, for an error line that shows what it got."""
    text = repr(value)
    return text if len(text) <= limit else text[: limit - 3] + "..."
