"""Numbers as people read them in tables, reports and messages (one formatting rule for all of them)."""

from __future__ import annotations

import math


def fmt(value, digits: int = 4) -> str:
    """``digits`` significant digits; ``–`` for a missing or non-finite value; integers as they are; a list
    joined by commas; a z-test's verdict (a dict) as ``reject`` / ``ok``; text as it is."""
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    if isinstance(value, str):
        return value
    if isinstance(value, dict):
        return "reject" if value.get("rejected") else "ok"
    if isinstance(value, list | tuple):
        return ", ".join(fmt(v, digits) for v in value)
    if isinstance(value, int) and not isinstance(value, bool):
        return str(value)
    return f"{value:.{digits}g}"
