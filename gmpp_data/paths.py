"""Where gmpp keeps derived files (convex decompositions, generated URDFs): one overridable cache folder."""

from __future__ import annotations

import os
from pathlib import Path


def cache_dir(*parts: str) -> Path:
    """The cache folder (``$GMPP_CACHE``, else ``$XDG_CACHE_HOME/gmpp``, else ``~/.cache/gmpp``), created on use.

    Everything in it can be deleted at any time; it is rebuilt from the inputs, keyed by content hashes.
    """
    root = os.environ.get("GMPP_CACHE")
    if root:
        base = Path(root)
    else:
        base = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "gmpp"
    path = base.joinpath(*parts)
    path.mkdir(parents=True, exist_ok=True)
    return path
