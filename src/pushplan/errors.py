"""The one exception family of pushplan, and the small helpers its messages share."""

import difflib
from collections.abc import Iterable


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


def did_you_mean(word: str, choices: Iterable[str]) -> str:
    """`; did you mean 'x'?` naming the choice closest to a mistyped `word` (difflib, as git and pip suggest), or ""."""
    close = difflib.get_close_matches(word, list(choices), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""
