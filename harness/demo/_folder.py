"""Paths inside the demo's folder as the report names them."""

from __future__ import annotations

from pathlib import Path


def relative(path: Path, root: Path) -> str:
    """``path`` relative to the demo's folder ``root``, with ``/`` as separator (the report model's paths)."""
    return path.relative_to(root).as_posix()
