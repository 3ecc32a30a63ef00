"""numba's cached kernels kept in step with every source file they were compiled from.

numba keys a cached kernel on its own file's modification time only (as its documentation says), but our
kernels inline helpers and read constants from other files: the fragment stage inlines the shaders' model,
the scan's edge functions, the layout's columns. After an edit of such a file its callers' cached machine code
would go on running the old helper. Installing the package rewrites every file (new times, so numba compiles
anew); a checkout being edited is where it bites, and there a stale kernel gives wrong images, so
:func:`drop_stale` removes the package's cached kernels whenever the digest of the sources kernels compile from
has changed since they were cached. Kernel modules call it before their first kernel runs.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

_PACKAGE = Path(__file__).resolve().parent
#: The folders whose modules define kernels or what kernels read (helpers, constants).
KERNEL_SOURCES = ("raster", "metrics", "shading")
_checked = False


def sources_digest(root: Path = _PACKAGE) -> str:
    """SHA-256 over the names and contents of the ``.py`` files of :data:`KERNEL_SOURCES` under ``root``."""
    digest = hashlib.sha256()
    for folder in KERNEL_SOURCES:
        for path in sorted((root / folder).glob("*.py")):
            digest.update(f"{folder}/{path.name}\0".encode())
            digest.update(path.read_bytes())
    return digest.hexdigest()


def drop_stale(root: Path = _PACKAGE) -> int:
    """Remove the cached kernels (numba's ``.nbi`` / ``.nbc`` files) beside the sources under ``root`` if those
    sources changed since the last call that found them; returns how many files were removed.

    Where the folders are not writable (numba then caches elsewhere, and the files were written by an
    installer) nothing is removed. Another process loading a kernel while its files go away compiles it
    instead (numba treats a missing cache file as no cache).
    """
    stamp = root / "__pycache__" / "kernel-sources.sha256"
    digest = sources_digest(root)
    try:
        if stamp.read_text() == digest:
            return 0
    except OSError:
        pass
    removed = 0
    for folder in KERNEL_SOURCES:
        for cached in (root / folder / "__pycache__").glob("*.nb[ic]"):
            try:
                cached.unlink()
                removed += 1
            except OSError:
                pass
    try:
        stamp.parent.mkdir(exist_ok=True)
        partial = stamp.with_name(f"{stamp.name}.{os.getpid()}")
        partial.write_text(digest)
        partial.replace(stamp)
    except OSError:
        pass
    return removed


def ensure_fresh() -> None:
    """:func:`drop_stale` for this package, once per process."""
    global _checked
    if not _checked:
        _checked = True
        drop_stale()
