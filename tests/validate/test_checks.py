"""A check's pass or fail (shown per check on the validate page) is the verdict's own threshold judgement."""

from __future__ import annotations

import pytest

from harness.metrics.thresholds import check_thresholds
from harness.validate.judge import Check


@pytest.mark.parametrize(("metric", "value", "limit"), [
    ("rmse", 0.02, 0.05), ("rmse", 0.05, 0.05), ("rmse", 0.08, 0.05),  # lower is better
    ("psnr", 40.0, 30.0), ("psnr", 30.0, 30.0), ("psnr", 20.0, 30.0),  # higher is better
    ("rmse", None, 0.05),  # no value: failed
])
def test_a_check_passes_exactly_where_its_threshold_reports_no_failure(metric, value, limit):
    report = {"all": {metric: value}}
    assert Check(metric, "all", limit, value, None).passed == (check_thresholds(report, [(metric, "all", limit)]) == [])
