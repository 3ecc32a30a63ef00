"""The README's figures, read from the README itself, so that a test can hold each near what it measures.

Every number in the README comes from a command in the repository; the test beside that command's code reads
the number with :func:`stated` and compares it with what it measures now (:func:`assert_near`), so a README
that drifts from the code fails the suite.
"""

from __future__ import annotations

import re
from pathlib import Path

README = Path(__file__).resolve().parent.parent / "README.md"
#: A figure measured on a noisy 2-core machine, or by a computation whose rounding differs across CPUs,
#: matches the README when within this factor of it.
NEAR_FACTOR = 2.0


def stated(pattern: str) -> tuple[str, ...]:
    """The groups of ``pattern`` (a regular expression over the README with its whitespace collapsed, so that
    line breaks do not matter) where it matches; it must match exactly once."""
    text = " ".join(README.read_text(encoding="utf-8").split())
    found = [m.groups() for m in re.finditer(pattern, text)]
    assert len(found) == 1, f"README: {pattern!r} matches {len(found)} times, expected once"
    return found[0]


def stated_number(pattern: str) -> float:
    """The one number ``pattern`` captures (its only group)."""
    (value,) = stated(pattern)
    return float(value)


def assert_near(readme_value: float, measured: float, factor: float = NEAR_FACTOR) -> None:
    """``measured`` within ``factor`` of the README's figure (both positive), or both exactly 0."""
    if readme_value == measured == 0:
        return
    assert readme_value > 0 and measured > 0, (readme_value, measured)
    ratio = measured / readme_value
    assert 1 / factor <= ratio <= factor, f"README says {readme_value:g}, measured {measured:g} (x{ratio:.3g})"
