"""User-facing errors.

Anything the user can fix (a bad file, an unknown name, a wrong shape) raises a `GmppError` whose message is
one line naming the file or value and the problem. The CLI prints that line and exits with code 2; anything
else is a bug and keeps its traceback.
"""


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
