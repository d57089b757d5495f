"""Files: where gmpp keeps derived files (one overridable cache folder), atomic writes, content hashes."""

from __future__ import annotations

import contextlib
import hashlib
import os
import tempfile
from pathlib import Path
from typing import BinaryIO, Callable, Iterator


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


def atomic_write(path: Path, data: bytes | Callable[[BinaryIO], None], skip_unchanged: bool = False) -> None:
    """Replace `path` with `data` (bytes, or a function writing to a binary handle) so that readers, and other
    processes writing the same file, only ever see the old or the complete new file: a temp file in the same
    folder, then os.replace. With `skip_unchanged`, identical bytes leave the file untouched."""
    path = Path(path)
    if skip_unchanged and isinstance(data, bytes) and path.is_file() and path.read_bytes() == data:
        return
    with atomic_path(path) as tmp, open(tmp, "wb") as handle:
        if isinstance(data, bytes):
            handle.write(data)
        else:
            data(handle)


@contextlib.contextmanager
def atomic_path(path: Path, suffix: str = ".tmp") -> Iterator[Path]:
    """A temp file beside `path` for writers that want a file name (h5py, rerun): it replaces `path` when the
    block ends normally and is removed when it raises, so `path` is only ever old or complete."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp's 0600 would make gmpp's files private, unlike open()'s
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def read_npz(path: Path, keys: tuple[str, ...]) -> dict | None:
    """The arrays `keys` of a cache or resume file, or None when it is absent, truncated or damaged (the caller
    recomputes it). Never unpickles."""
    import zipfile
    import zlib

    import numpy as np

    if not Path(path).is_file():
        return None
    try:
        with np.load(path, allow_pickle=False) as data:
            return {key: data[key] for key in keys}
    except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile, zlib.error):
        return None


def sha256_file(path: Path) -> str:
    """Hex sha256 of a file's bytes, read in 1 MiB blocks (provenance and cache keys)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def safe_name(name: str, keep: str = "._-") -> str:
    """`name` as a file or folder name: letters, digits and the characters in `keep`; anything else becomes _."""
    return "".join(c if c.isalnum() or c in keep else "_" for c in name)
