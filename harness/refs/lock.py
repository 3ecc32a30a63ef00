"""One build at a time writes a set: the build lock, the stray temporaries of writes that were killed, and
what a failed build leaves.

``build`` runs inside :func:`building`: it holds an exclusive lock (``flock``) on :data:`LOCK` in the set, and
removes the set's stray temporaries (``.NAME.XXXXXXXX.tmp``, see :mod:`harness.imageio`) when it starts and when
it ends, interrupted or not. While no build holds the lock, any temporary there is a stray; while one does, its
temporaries are its writes in progress. The lock file goes when the build ends, and so do the folders that a
failed build created and left empty: only a build killed outright (SIGKILL) leaves its lock file, unlocked.
"""

from __future__ import annotations

import contextlib
import fcntl
import itertools
import os
from collections.abc import Iterator
from pathlib import Path

from harness import interrupts
from harness.errors import UserError
from harness.refs.manifest import ITEMS_DIR

#: The file a build locks (``flock``) while it writes the set.
LOCK = ".build.lock"


@contextlib.contextmanager
def building(out: Path) -> Iterator[None]:
    """Create the set's folder ``out`` if needed and hold its :func:`build_lock` inside the block, with no
    :func:`strays` when it starts and when it ends. When the block fails (an exception, Ctrl-C), the folders
    it created and left empty (the records', the set's, those above) are removed: nothing is left of a build
    that finished no item."""
    created = _missing_folders(out / ITEMS_DIR)
    try:
        out.mkdir(parents=True, exist_ok=True)
        with build_lock(out):
            remove_strays(out)  # of an earlier build that was killed
            try:
                yield
            finally:
                # Interrupted, failed or done: the build's workers have stopped, so any temporary left is a
                # stray. (A task that a remote dask cluster still runs finds its temporary gone, and fails.)
                remove_strays(out)
    except BaseException:
        for folder in created:  # deepest first
            with contextlib.suppress(OSError):  # not empty: it holds what the build finished, or others' files
                folder.rmdir()
        raise


def _missing_folders(path: Path) -> list[Path]:
    """``path`` and the folders above it that do not exist yet, deepest first: what creating it creates."""
    return list(itertools.takewhile(lambda folder: not os.path.lexists(folder), (path, *path.parents)))


@contextlib.contextmanager
def build_lock(out: Path) -> Iterator[None]:
    """Hold the set's build lock inside the block, or raise UserError when another build holds it. The lock
    goes with the process that holds it, however it ends; its file is removed when the block ends."""
    descriptor = None
    try:
        with interrupts.deferred():  # Ctrl-C once the lock is held or not at all, never with its file unowned
            descriptor = _lock(out / LOCK)
        yield
    finally:
        if descriptor is not None:
            (out / LOCK).unlink(missing_ok=True)  # while still holding it, so that no other build holds this file
            os.close(descriptor)


def _lock(path: Path) -> int:
    """An open descriptor of the lock file ``path``, locked (created if needed)."""
    while True:
        descriptor = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(descriptor)
            raise UserError(f"{path.parent}: another `harness refs build` is writing this set (it holds {path}); "
                            "wait for it to finish") from None
        if _is_current(descriptor, path):
            return descriptor
        # The build that held the lock removed its file after we opened it: what we hold locks nothing.
        os.close(descriptor)


def _is_current(descriptor: int, path: Path) -> bool:
    """Whether the open file ``descriptor`` is still the file at ``path`` (not removed or replaced since)."""
    try:
        return os.path.samestat(os.fstat(descriptor), os.stat(path))
    except FileNotFoundError:
        return False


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
