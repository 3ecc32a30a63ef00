"""Image comparison: error metrics, masks from reference AOVs, error maps, and :func:`compare` over them all.

Every metric has the scikit-image-style signature ``metric(image_true, image_test, *, mask=None, ...)`` with
``(H, W)`` or ``(H, W, C)`` float images and an optional boolean ``(H, W)`` mask; metrics whose value is the
mean of a per-pixel map take ``full=True`` to return ``(value, map)`` too. Accumulation is in float64.
"""

from harness.metrics.compare import DEFAULT_METRICS, METRICS, compare
from harness.metrics.error_maps import ERROR_MAP_KINDS, error_map, write_error_maps
from harness.metrics.masks import (
    background,
    covered,
    highlight,
    interior,
    object_mask,
    self_occlusion_band,
    shadowed,
    silhouette_band,
    standard_masks,
)
from harness.metrics.perceptual import delta_e, flip, flip_hdr, ssim
from harness.metrics.pixelwise import max_abs, max_rel, mean_abs, mean_rel, p95_abs, p99_abs, psnr, rmse
from harness.metrics.statistical import z_test

__all__ = [
    "DEFAULT_METRICS",
    "ERROR_MAP_KINDS",
    "METRICS",
    "background",
    "compare",
    "covered",
    "delta_e",
    "error_map",
    "flip",
    "flip_hdr",
    "highlight",
    "interior",
    "max_abs",
    "max_rel",
    "mean_abs",
    "mean_rel",
    "object_mask",
    "p95_abs",
    "p99_abs",
    "psnr",
    "rmse",
    "shadowed",
    "self_occlusion_band",
    "silhouette_band",
    "ssim",
    "standard_masks",
    "write_error_maps",
    "z_test",
]
