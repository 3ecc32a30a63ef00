"""The Mitsuba benchmark runs and reports every ratio (a smoke test: timings are not asserted in CI)."""

from __future__ import annotations

import math

from harness.bench.mitsuba import bench_mitsuba


def test_bench_mitsuba_reports_ratios_of_the_same_run():
    result = bench_mitsuba(size=32, repeats=1)
    assert set(result["ratios"]) == {"bsdf", "emitter", "integrator", "integrator_with_aovs"}
    assert all(math.isfinite(r) and r > 0 for r in result["ratios"].values())
    assert all(c["compile_s"] > 0 and c["median_s"] > 0 for c in result["cases"].values())
