"""Where output goes: scene names as file names, and whether an output path can be written at all.

Every verb checks its outputs with :func:`check_output_file` / :func:`check_output_dir` before it does any
work, so that an unwritable ``--out`` is one line and exit status 2, not a traceback after minutes of
rendering; and every name that comes from a scene file (its ``name``, an object's name) goes through
:func:`safe_name` before it becomes part of a path, so that a scene cannot write outside ``--out``.
"""

from __future__ import annotations

import os
import re
import tempfile
from pathlib import Path

from harness.errors import UserError


def safe_name(name: str) -> str:
    """``name`` as a single file-name component: characters other than letters, digits, ``_ . -`` become
    ``_``, and a leading dot does too (no hidden files, never ``.`` or ``..``)."""
    cleaned = re.sub(r"[^A-Za-z0-9_.-]", "_", str(name))
    return re.sub(r"^\.", "_", cleaned) or "_"


def _probe(folder: Path, option: str, path: Path) -> None:
    """Create and delete a file in ``folder``: the one test that a read-only file system, missing
    permissions and pseudo-file systems (``/sys``, ``/proc``) all fail alike."""
    try:
        descriptor, probe = tempfile.mkstemp(prefix=".harness-write-test-", dir=folder)
    except OSError as exc:
        raise UserError(f"{option}: cannot write {path}: {exc.strerror or exc} (in {folder})") from None
    os.close(descriptor)
    os.unlink(probe)


def _existing_ancestor(path: Path, option: str, original: Path) -> Path:
    """The nearest folder above ``path`` that exists; UserError when that is a file."""
    folder = path.parent
    while not os.path.lexists(folder):
        folder = folder.parent
    if not folder.is_dir():
        raise UserError(f"{option}: cannot write {original}: {folder} is a file, not a folder")
    return folder


def check_output_file(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check, without creating anything, that a file can be written at ``path``; return it as a Path.

    Missing folders above it count as creatable when the nearest existing one is a writable folder.

    Raises
    ------
    harness.errors.UserError
        Naming ``option`` when ``path`` is a folder, a folder above it is a file, or the nearest existing
        folder cannot be written.
    """
    original = Path(path)
    absolute = Path(os.path.abspath(original))
    if absolute.is_dir():
        raise UserError(f"{option}: {original} is a folder; give the name of a file to write")
    if os.path.lexists(absolute) and not absolute.is_file():
        raise UserError(f"{option}: {original} exists and is not a regular file")
    _probe(_existing_ancestor(absolute, option, original), option, original)
    return original


def check_output_dir(path: str | os.PathLike, option: str = "--out") -> Path:
    """Check, without creating anything, that ``path`` is or can become a writable folder; return it.

    Raises
    ------
    harness.errors.UserError
        Naming ``option`` when ``path`` or a folder above it is a file, or it cannot be written.
    """
    original = Path(path)
    absolute = Path(os.path.abspath(original))
    if absolute.is_dir():
        _probe(absolute, option, original)
        return original
    if os.path.lexists(absolute):
        raise UserError(f"{option}: {original} is a file, not a folder")
    _probe(_existing_ancestor(absolute, option, original), option, original)
    return original
