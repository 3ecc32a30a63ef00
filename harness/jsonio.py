"""JSON files, written one way everywhere: strict JSON, atomically.

Strict: NaN and ±inf (which JSON has no numbers for) become ``null``, NumPy scalars and arrays Python numbers
and lists, tuples lists, keys strings. A reader in any language gets valid JSON, and a missing value reads as
missing. Every file is written to a temporary beside it and moved over it when complete
(:func:`harness.atomic.atomic_path`), so no reader sees half a file.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from harness.atomic import atomic_path


def jsonable(value):
    """``value`` with NumPy scalars and arrays as Python numbers and lists, non-finite floats as None, paths as
    text."""
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [jsonable(v) for v in value]
    if isinstance(value, np.ndarray):
        return jsonable(value.tolist())
    if isinstance(value, bool | np.bool_):
        return bool(value)
    if isinstance(value, int | np.integer):
        return int(value)
    if isinstance(value, float | np.floating):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, Path):
        return str(value)
    return value


def dumps(data, *, indent: int | None = 2, sort_keys: bool = True) -> str:
    """:func:`jsonable` ``data`` as strict JSON text."""
    return json.dumps(jsonable(data), indent=indent, sort_keys=sort_keys, allow_nan=False)


def write_json(path: str | Path, data, *, sort_keys: bool = True) -> None:
    """Write ``data`` to ``path`` as indented strict JSON, atomically (keys sorted unless ``sort_keys=False``,
    which keeps insertion order)."""
    with atomic_path(path) as temporary:
        temporary.write_text(dumps(data, sort_keys=sort_keys) + "\n")
