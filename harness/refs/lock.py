"""One build at a time writes a set: the build lock, and the stray temporaries of writes that were killed.

``build`` holds an exclusive lock (``flock``) on :data:`LOCK` in the set while it runs, and removes the set's
stray temporaries (``.NAME.XXXXXXXX.tmp``, see :mod:`harness.imageio`) when it starts and when it ends,
interrupted or not. While no build holds the lock, any temporary there is a stray; while one does, its
temporaries are its writes in progress.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
from collections.abc import Iterator
from pathlib import Path

from harness.errors import UserError
from harness.refs.manifest import ITEMS_DIR

#: The file a build locks (``flock``) while it writes the set.
LOCK = ".build.lock"


@contextlib.contextmanager
def build_lock(out: Path) -> Iterator[None]:
    """Hold the set's build lock inside the block, or raise UserError when another build holds it. The lock
    goes with the process that holds it, however it ends."""
    descriptor = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(f"{out}: another `harness refs build` is writing this set (it holds {out / LOCK}); "
                            "wait for it to finish") from None
        yield
    finally:
        os.close(descriptor)


def build_running(out: Path) -> bool:
    """Whether a build holds the set's lock now."""
    try:
        descriptor = os.open(out / LOCK, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(descriptor, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(descriptor)  # also releases the shared lock
    return False


def strays(out: Path) -> list[Path]:
    """The temporaries of atomic writes (:func:`harness.atomic.is_temporary`) in the set and its records'
    folder: left by processes killed while writing, when no build is running."""
    from harness.atomic import is_temporary

    return sorted(f for folder in (out, out / ITEMS_DIR) if folder.is_dir()
                  for f in folder.iterdir() if is_temporary(f.name) and f.is_file())


def remove_strays(out: Path) -> None:
    """Delete the set's :func:`strays`; only while holding its build lock, so that they are no other
    build's writes in progress."""
    for f in strays(out):
        f.unlink(missing_ok=True)
