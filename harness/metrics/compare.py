"""All metrics over all masks in one validated call: the table the CLI reports."""

from __future__ import annotations

import inspect
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from harness.metrics import perceptual, pixelwise, statistical
from harness.metrics._core import PixelValues, check_mask, check_pair

#: Metric name -> function ``f(image_true, image_test, *, mask=None, **options)``.
METRICS: Mapping[str, Callable[..., Any]] = {
    "mean_abs": pixelwise.mean_abs,
    "max_abs": pixelwise.max_abs,
    "p95_abs": pixelwise.p95_abs,
    "p99_abs": pixelwise.p99_abs,
    "mean_rel": pixelwise.mean_rel,
    "max_rel": pixelwise.max_rel,
    "rmse": pixelwise.rmse,
    "psnr": pixelwise.psnr,
    "ssim": perceptual.ssim,
    "flip": perceptual.flip,
    "flip_hdr": perceptual.flip_hdr,
    "delta_e": perceptual.delta_e,
    "z_test": statistical.z_test,
}
# Each metric's prepare function; its keyword-only parameters are the metric's options.
_PREPARE: Mapping[str, Callable[..., PixelValues]] = {
    **pixelwise.PREPARE,
    **perceptual.PREPARE,
    **statistical.PREPARE,
}
#: What :func:`compare` computes when ``metrics`` is not given: all but ``z_test``, which needs a variance.
DEFAULT_METRICS: tuple[str, ...] = tuple(name for name in METRICS if name != "z_test")


def metric_options(prepare: Callable[..., PixelValues]) -> dict[str, inspect.Parameter]:
    """The keyword-only parameters (options) of a prepare function."""
    return {
        name: parameter
        for name, parameter in inspect.signature(prepare).parameters.items()
        if parameter.kind is inspect.Parameter.KEYWORD_ONLY
    }


def _check_metric_names(metrics: Sequence[str] | None) -> list[str]:
    if metrics is None:
        return list(DEFAULT_METRICS)
    if isinstance(metrics, str):
        metrics = [metrics]
    unknown = [name for name in metrics if name not in METRICS]
    if unknown:
        raise ValueError(f"metrics: unknown {unknown}; choose from {list(METRICS)}")
    if not metrics:
        raise ValueError(f"metrics is empty; choose from {list(METRICS)}")
    return list(dict.fromkeys(metrics))


def _route_options(names: list[str], options: Mapping[str, Any]) -> dict[str, dict[str, Any]]:
    routed = {name: {} for name in names}
    accepted: set[str] = set()
    for name in names:
        for option, parameter in metric_options(_PREPARE[name]).items():
            accepted.add(option)
            if option in options:
                routed[name][option] = options[option]
            elif parameter.default is inspect.Parameter.empty:
                raise ValueError(f"metric {name!r} needs the option {option}=...")
    unused = sorted(set(options) - accepted)
    if unused:
        raise ValueError(f"options {unused} are accepted by none of the metrics {names}")
    return routed


def compare(
    image_true: np.ndarray,
    image_test: np.ndarray,
    *,
    metrics: Sequence[str] | None = None,
    masks: Mapping[str, np.ndarray] | None = None,
    **options: Any,
) -> dict[str, dict[str, Any]]:
    """Evaluate metrics over the whole image and over each mask.

    Parameters
    ----------
    image_true, image_test : ndarray
        Reference and test images, ``(H, W)`` or ``(H, W, C)`` (``flip``, ``flip_hdr``, ``delta_e``: RGB).
    metrics : sequence of str, optional
        Names from :data:`METRICS`; default :data:`DEFAULT_METRICS`.
    masks : mapping of str to ndarray, optional
        Named boolean ``(H, W)`` masks (e.g. :func:`harness.metrics.masks.standard_masks`). ``"all"`` is
        reserved for the whole image, which is always reported.
    **options
        Passed to every selected metric that has an option of that name (``data_range`` to ``psnr`` and
        ``ssim``, ``rel_floor``, ``exposure``, ``ppd``, ``win_size``, and ``variance_true`` etc. to
        ``z_test``).

    Returns
    -------
    dict
        Mask name -> ``{"count": pixels in the mask, metric: value, ...}``, ``"all"`` first. Values are plain
        floats (``inf`` for the PSNR of identical images); ``z_test`` gives a dict (see
        :func:`harness.metrics.statistical.z_test`). A metric with no pixels to average (an empty mask, or
        SSIM on a mask inside its border strip) is ``None``, so the result serialises to JSON.

    Raises
    ------
    ValueError
        For invalid images or masks, an unknown metric, an option no selected metric accepts, a missing
        required option, or an invalid option value.
    """
    names = _check_metric_names(metrics)
    routed = _route_options(names, options)
    true, test = check_pair(image_true, image_test)
    checked: dict[str, np.ndarray | None] = {"all": None}
    for mask_name, mask in (masks or {}).items():
        if mask_name == "all":
            raise ValueError('masks: the name "all" is reserved for the whole image; rename that mask')
        checked[mask_name] = check_mask(mask, true.shape[:2], name=f"masks[{mask_name!r}]")
    counts = {mask_name: true.shape[0] * true.shape[1] if mask is None else int(np.count_nonzero(mask))
              for mask_name, mask in checked.items()}
    report: dict[str, dict[str, Any]] = {mask_name: {"count": count} for mask_name, count in counts.items()}
    # One metric's map at a time, reduced over every mask and then dropped: holding all of them (a dozen
    # (H, W, 3) float64 maps) took more memory than everything else together.
    for name in names:
        prepared = _PREPARE[name](true, test, **routed[name])
        for mask_name, mask in checked.items():
            report[mask_name][name] = prepared.reduce(mask) if counts[mask_name] else None
        del prepared
    return report
