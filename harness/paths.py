"""Scene names as file names: every name that comes from a scene file (its ``name``, an object's name) goes
through :func:`safe_name` before it becomes part of a path, so that a scene cannot write outside its output
folder. (Whether an output path can be written at all, the command line checks before any work:
:func:`harness.cli.console.check_output_file`.)
"""

from __future__ import annotations

import re


def safe_name(name: str) -> str:
    """``name`` as a single file-name component: characters other than letters, digits, ``_ . -`` become
    ``_``, and a leading dot does too (no hidden files, never ``.`` or ``..``)."""
    cleaned = re.sub(r"[^A-Za-z0-9_.-]", "_", str(name))
    return re.sub(r"^\.", "_", cleaned) or "_"


