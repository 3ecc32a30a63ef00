"""Numerical stability at the extremes: both backends, both precisions, against the float64 oracle.

``harness stability [--strict] [--json]`` (:mod:`harness.cli.stability`) runs:

- :mod:`harness.stability.cosn`: cosⁿα in float32, the naive ``pow(R·V, n)`` against the stable
  ``exp(n·log1p(−|R−V|²/2))`` that the oracle, the plugins and the rasterizer use, over n and α;
- :mod:`harness.stability.cases`: every extreme of the issue (exponents, grazing angles, lights on the
  surface or 1e30 away, spot cones of 0°, 90°, 180°, intensities from 1e-30 to float32 overflow, degenerate
  geometry, a camera inside an object, the near plane, scenes far from the origin) on Mitsuba (float32)
  and the rasterizer (float32 and float64), each compared with the oracle at its own inputs;
- :mod:`harness.stability.judge`: each value against the interval of the error model
  (:mod:`harness.shading.error_model`), the model's bound, and the verdict: accurate, bounded only or failed.

>>> from harness.stability import run_cases
>>> rows = run_cases()  # doctest: +SKIP
>>> {r.status for r in rows}  # doctest: +SKIP
{'accurate', 'bounded only'}
"""

from harness.stability.cases import Row, run_cases
from harness.stability.cosn import CosPowerRow, cos_power_table, issue_example
from harness.stability.judge import Verdict

__all__ = ["CosPowerRow", "Row", "Verdict", "cos_power_table", "issue_example", "run_cases"]
