"""The one exception family of pushplan."""


class PushplanError(Exception):
    """Bad input or an impossible request; the message names the problem in one line."""
