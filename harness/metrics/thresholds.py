"""Thresholds on metrics: ``METRIC[@MASK]=VALUE`` parsed, validated and checked against a :func:`compare` report.

A threshold ``(metric, mask, limit)`` fails when the metric on that mask is above ``limit`` (below it, for the
metrics in :data:`~harness.registry.HIGHER_IS_BETTER`). Errors are :class:`harness.errors.ParameterError`
naming the parameter that held the bad value (``thresholds`` unless the caller says otherwise).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from harness.errors import ParameterError
from harness.metrics.compare import DEFAULT_METRICS
from harness.metrics.masks import is_mask_name
from harness.registry import HIGHER_IS_BETTER, MASK_NAMES, METRIC_INFO

#: The metrics computed from two images alone (``z_test`` needs per-pixel variances as well).
IMAGE_METRICS = DEFAULT_METRICS

Threshold = tuple[str, str, float]


def check_metric(name: str, parameter: str = "metrics") -> None:
    """ParameterError unless ``name`` is one of :data:`IMAGE_METRICS`."""
    if name not in IMAGE_METRICS:
        why = (" (it needs per-pixel variances, which two images do not give; call harness.metrics.z_test)"
               if name == "z_test" else "")
        raise ParameterError(parameter, f"unknown metric {name!r}{why}; allowed: {', '.join(IMAGE_METRICS)}")


def threshold(metric: str, mask: str, limit, parameter: str = "thresholds", *, label: str | None = None) -> Threshold:
    """A validated threshold: a known metric, a known mask (``all`` included), a finite number as the limit
    (a NaN limit never fails, an infinite one always or never). ``label`` names it in messages (default
    ``METRIC@MASK=LIMIT``)."""
    label = repr(label if label is not None else f"{metric}@{mask}={limit}")
    check_metric(metric, parameter)
    if not is_mask_name(mask):
        raise ParameterError(parameter, f"{label}: unknown mask {mask!r}; masks: {', '.join(MASK_NAMES)}")
    try:
        value = float(limit)
    except (TypeError, ValueError):
        raise ParameterError(parameter, f"{label}: {limit!r} is not a number") from None
    if not math.isfinite(value):
        raise ParameterError(parameter, f"{label}: the limit must be a finite number, got {limit}")
    info = METRIC_INFO.get(metric)  # the others are error magnitudes: never negative
    low, high = (info.low, info.high) if info is not None else (0.0, math.inf)
    if metric in HIGHER_IS_BETTER and value > high:
        raise ParameterError(parameter, f"{label}: can never pass, {metric} is at most {high:g}")
    if metric not in HIGHER_IS_BETTER and value < low:
        raise ParameterError(parameter, f"{label}: can never pass, {metric} is at least {low:g}")
    return metric, mask, value


def parse_thresholds(items: Iterable[str], parameter: str = "thresholds") -> list[Threshold]:
    """``METRIC=VALUE`` or ``METRIC@MASK=VALUE`` -> (metric, mask, value); the mask defaults to ``all``."""
    out = []
    for item in items:
        key, sep, value = item.partition("=")
        metric, _, mask = key.partition("@")
        if not sep or not metric:
            raise ParameterError(parameter, f"expected METRIC=VALUE or METRIC@MASK=VALUE, got {item!r}")
        out.append(threshold(metric, mask or "all", value, parameter, label=item))
    return out


def meets(metric: str, value: float, limit: float) -> bool:
    """Whether ``value`` of ``metric`` meets the threshold ``limit``: not below it for a metric where higher is
    better (:data:`~harness.registry.HIGHER_IS_BETTER`), not above it otherwise."""
    return not ((value < limit) if metric in HIGHER_IS_BETTER else (value > limit))


def check_thresholds(report: dict, thresholds: Iterable[Threshold]) -> list[str]:
    """One line per threshold that fails on ``report`` (:func:`harness.metrics.compare`'s), or that has no value
    there (its mask absent or empty)."""
    failures = []
    for metric, mask, limit in thresholds:
        value = report.get(mask, {}).get(metric)
        if value is None:
            failures.append(f"{metric}@{mask}: no value (mask absent or empty)")
        elif not meets(metric, value, limit):
            word = "below" if metric in HIGHER_IS_BETTER else "above"
            failures.append(f"{metric}@{mask} = {value:.6g} is {word} the threshold {limit:g}")
    return failures
