"""Every extreme of the sweep, on Mitsuba (float32) and the rasterizer (float32, float64), against the oracle.

Each case is one test, and each of its three rows is asserted: it ran (a backend that cannot run fails in CI),
it is finite (no NaN; inf only where the true value overflows the output type) and every value lies in the
interval of the error model (:mod:`harness.shading.error_model`). Accuracy is claimed only where the model
says the precision can deliver it.
"""

from __future__ import annotations

import pytest
from environment_support import llvm_missing, require

from harness.shading.error_model import accurate_up_to
from harness.stability.cases import BACKEND_PRECISIONS, TRANSLATIONS, TranslationCase, probe_cases, render_cases

CASES = [c.name for c in probe_cases()] + [c.name for c in render_cases()] + \
    [TranslationCase(offset).name for offset in TRANSLATIONS]


def test_case_names_are_unique():
    assert len(set(CASES)) == len(CASES)


@pytest.mark.parametrize("case", CASES)
def test_every_backend_ran_and_lies_in_the_error_models_interval(sweep_rows, case):
    rows = [r for r in sweep_rows if r.case == case]
    assert [(r.backend, r.precision) for r in rows] == list(BACKEND_PRECISIONS)
    for row in rows:
        if row.skipped:
            require(f"{row.backend} {row.precision} did not run: {row.note} ({llvm_missing()})")
        v = row.verdict
        assert v.finite, f"{row.backend} {row.precision}: NaN, or inf where the true value is finite"
        assert v.within, f"{row.backend} {row.precision}: a value outside its interval or its bound"
        assert v.usage is None or v.usage <= 1.0


@pytest.mark.parametrize("label", ["0", "1", "1e3", "1e6", "1e9", "1e30"])
def test_a_highlight_is_called_accurate_exactly_up_to_the_exponent_the_model_claims(sweep_rows, label):
    """Rows of the exponent cases are accurate where n <= accurate_up_to(precision), bounded only beyond."""
    n = float(label)
    for row in (r for r in sweep_rows if r.case == f"exponent n={label}" and not r.skipped):
        expected = "accurate" if n <= accurate_up_to(row.precision) else "bounded only"
        assert row.status == expected, (row.backend, row.precision, row.verdict)


def test_float32_cannot_be_called_accurate_at_n_1e30_in_any_backend(sweep_rows):
    rows = [r for r in sweep_rows if r.case == "exponent n=1e30" and not r.skipped]
    assert rows and all(r.status == "bounded only" and r.verdict.accurate == 0 for r in rows)


@pytest.mark.parametrize("case", ["exponent n=1e6", "spot edge 30", "far light 1e30", "degenerate triangles"])
def test_cases_judge_most_points_as_accurate(sweep_rows, case):
    """The model's intervals must not swallow the cases whose point is accuracy (it would make them vacuous)."""
    for row in (r for r in sweep_rows if r.case == case and not r.skipped):
        assert row.verdict.accurate >= 0.9 * row.verdict.points, row.verdict


def test_the_error_models_bounds_are_used_not_vacuous(sweep_rows):
    """Somewhere a backend uses more than a tenth of its allowance: the bounds are within 10x of real errors."""
    usages = [r.verdict.usage for r in sweep_rows if r.verdict is not None and r.verdict.usage is not None]
    assert max(usages) > 0.1
