"""Atomic file writes: a file is written to a temporary beside it and moved over it (:func:`os.replace`) only once
complete, so readers never see half a file and a failed write leaves an existing file untouched.

A process killed mid-write (SIGKILL) leaves its temporary, ``.NAME.XXXXXXXX.tmp`` (:func:`is_temporary`), behind;
a process ending itself at once removes its own first (:func:`discard_in_flight`). A leaf: imports nothing of the
harness.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path

# mkstemp creates files readable by the owner only; written files get the usual permissions instead.
_UMASK = os.umask(0)
os.umask(_UMASK)
_FILE_MODE = 0o666 & ~_UMASK
# Temporaries of atomic_path: ".NAME." + mkstemp's random part + ".tmp".
_TEMPORARY_PREFIX, _TEMPORARY_SUFFIX = ".", ".tmp"
# Temporaries of this process's atomic writes in progress.
_in_flight: set[Path] = set()


def is_temporary(name: str) -> bool:
    """Whether a file name is that of a temporary of :func:`atomic_path`."""
    return name.startswith(_TEMPORARY_PREFIX) and name.endswith(_TEMPORARY_SUFFIX) and name.count(".") >= 3


def discard_in_flight() -> None:
    """Delete the temporaries of this process's atomic writes in progress, for a process about to end itself
    without unwinding (:func:`os._exit`): their destinations stay as they were."""
    for temporary in list(_in_flight):
        temporary.unlink(missing_ok=True)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Yield a temporary path next to ``path``; move it onto ``path`` when the block succeeds.

    On an exception the temporary file is deleted and ``path`` (if it exists) is left as it was.

    Parameters
    ----------
    path
        Destination file. Its directory must exist.

    Yields
    ------
    Path
        Where the caller writes the complete file.
    """
    destination = Path(path)
    descriptor, temporary = tempfile.mkstemp(prefix=f"{_TEMPORARY_PREFIX}{destination.name}.",
                                             suffix=_TEMPORARY_SUFFIX, dir=destination.parent)
    os.close(descriptor)
    temporary = Path(temporary)
    _in_flight.add(temporary)
    try:
        os.chmod(temporary, _FILE_MODE)
        yield temporary
        os.replace(temporary, destination)
    finally:
        temporary.unlink(missing_ok=True)
        _in_flight.discard(temporary)
