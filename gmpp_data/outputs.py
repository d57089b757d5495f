"""The one policy every command that writes follows (README, CLI tour).

`prepare_output(path, overwrite=..., resumable=...)` is a context manager that each writer enters *before* any
work and holds for the command's life:

1. the destination is checked: the output's parent folder exists or can be created, and is writable; else a
   one-line `OutputError` naming it (never a traceback after the work);
2. an existing output is refused unless `overwrite` (replace it; the old file stays in place until the new
   one is complete) or `resumable` (the command continues, or checks, what is there itself);
3. an exclusive lock is taken on `<out>.lock` beside the output (`fcntl.flock`, released by the kernel when
   the process dies, so a killed command never leaves a stale lock): a second writer of the same output gets
   a one-line error and touches nothing of the first's. What lies beside a locked output (a `.partial` file,
   parts) belongs to the live holder; what lies beside an unlocked one was left by a run that ended.

The lock file is removed when the block ends. A lock file left by a killed process holds no lock and is simply
taken over.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from pathlib import Path
from typing import Iterator

from gmpp_data.errors import GmppError


class OutputError(GmppError):
    """An output cannot be written: unwritable folder, an existing output without --overwrite, or a lock held
    by another command."""


def lock_path(path: Path) -> Path:
    """The lock file of an output: `<out>.lock` beside it."""
    path = Path(path)
    return path.with_name(path.name + ".lock")


def check_destination(path: Path) -> None:
    """Raise OutputError unless `path`'s parent folder exists (or can be created) and is writable."""
    parent = Path(os.path.abspath(path)).parent
    existing = parent
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise OutputError(f"{parent}: cannot create the output folder ({existing} is a file)")
    if not os.access(existing, os.W_OK | os.X_OK):
        if existing == parent:
            raise OutputError(f"{parent}: output folder is not writable")
        raise OutputError(f"{parent}: cannot create the output folder ({existing} is not writable)")


def check_output(path: Path, overwrite: bool = False, resumable: bool = False) -> None:
    """The checks of `prepare_output` without the lock (destination, then an existing output)."""
    path = Path(path)
    check_destination(path)
    if path.exists() and not (overwrite or resumable):
        raise OutputError(f"{path}: exists (use --overwrite to replace it)")


@contextlib.contextmanager
def output_lock(path: Path) -> Iterator[Path]:
    """Hold the exclusive lock of output `path` (its parent folder must exist); OutputError when another
    process holds it. Yields the lock file's path."""
    lock = lock_path(path)
    while True:
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o666)
        except OSError as error:
            raise OutputError(f"{lock.parent}: cannot write in the output folder ({error.strerror})") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            os.close(fd)
            holder = _holder(lock)
            raise OutputError(f"{path}: another gmpp command{holder} is writing it (lock {lock}); wait for it or choose another output") from None
        try:  # the previous holder may have removed the file between our open and flock: lock the current one
            current = os.stat(lock).st_ino == os.fstat(fd).st_ino
        except FileNotFoundError:
            current = False
        if current:
            break
        os.close(fd)
    try:
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield lock
    finally:
        with contextlib.suppress(OSError):
            os.unlink(lock)  # while still holding it, so no other process can hold this inode
        os.close(fd)


def _holder(lock: Path) -> str:
    try:
        pid = lock.read_text().strip()
    except OSError:
        return ""
    return f" (process {pid})" if pid.isdigit() else ""


@contextlib.contextmanager
def prepare_output(path: Path, overwrite: bool = False, resumable: bool = False) -> Iterator[Path]:
    """Check and lock output `path` for the block (module docstring); creates its parent folder. Enter it before
    any work; the caller writes `path` atomically (gmpp_data.paths) inside the block."""
    path = Path(path)
    check_output(path, overwrite, resumable)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as error:
        raise OutputError(f"{path.parent}: cannot create the output folder ({error.strerror})") from None
    with output_lock(path):
        yield path
