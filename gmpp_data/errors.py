"""User-facing errors.

Anything the user can fix (a bad file, an unknown name, a wrong shape) raises a `GmppError` whose message is
one line naming the file or value and the problem. The CLI prints that line and exits with code 2; anything
else is a bug and keeps its traceback.
"""


def first_line(error: BaseException, limit: int = 160) -> str:
    """An exception's message cut to its first line and `limit` characters (its type's name when it has no
    message), for quoting a library's error inside a one-line GmppError."""
    text = str(error).strip()
    return (text.splitlines()[0] if text else type(error).__name__)[:limit]


class GmppError(Exception):
    """A problem with the user's input, described in one line."""

    def __init__(self, message: str):
        super().__init__(" ".join(str(message).split()))


class AssetError(GmppError):
    """An asset (URDF, mesh, object, asset folder) is missing, unknown or malformed."""


class URDFError(AssetError):
    """A URDF is malformed, unsafe or describes something gmpp cannot use."""


class ConfigError(GmppError):
    """A configuration file or value is invalid."""
