"""What every metric shares: validation of an image pair and a mask, and reduction of per-pixel values.

A metric is split in two so that :func:`harness.metrics.compare` can evaluate it over many masks while
computing the expensive part (SSIM, FLIP, colour conversion) once: a *prepare* function maps a validated pair
to :class:`PixelValues`, and :meth:`PixelValues.reduce` turns the values selected by a mask into the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np


def check_pair(image_true: np.ndarray, image_test: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Validate a reference/test pair and return both as float64 ``(H, W, C)`` arrays.

    ``(H, W)`` inputs become ``(H, W, 1)``.

    Raises
    ------
    ValueError
        If either is not 2-D or 3-D, if their ``H, W`` or channel counts differ, or if either has NaN or
        infinite values (the message says in how many pixels).
    """
    arrays = []
    for name, image in (("image_true", image_true), ("image_test", image_test)):
        array = np.asarray(image, dtype=np.float64)
        if array.ndim == 2:
            array = array[..., np.newaxis]
        if array.ndim != 3 or array.shape[0] == 0 or array.shape[1] == 0:
            raise ValueError(f"{name} must be a non-empty (H, W) or (H, W, C) array, got shape {array.shape}")
        finite = np.isfinite(array)
        # Counting the bad pixels reduces along the channels, twenty times slower than the test of all values.
        if not finite.all():
            bad_pixels = np.count_nonzero(~finite.all(axis=-1))
            raise ValueError(f"{name} has NaN or infinite values in {bad_pixels} pixels")
        arrays.append(array)
    true, test = arrays
    if true.shape[:2] != test.shape[:2]:
        raise ValueError(f"image_test is {test.shape[:2]} pixels (H, W) but image_true is {true.shape[:2]}")
    if true.shape[2] != test.shape[2]:
        raise ValueError(f"image_test has {test.shape[2]} channels but image_true has {true.shape[2]}")
    return true, test


def check_mask(mask: np.ndarray | None, shape: tuple[int, int], name: str = "mask") -> np.ndarray | None:
    """Validate a boolean ``(H, W)`` pixel mask (``None`` means every pixel).

    Raises
    ------
    ValueError
        If the mask is not boolean or not of shape ``shape``.
    """
    if mask is None:
        return None
    mask = np.asarray(mask)
    if mask.dtype != np.bool_:
        raise ValueError(f"{name} must be a boolean array, got dtype {mask.dtype}; convert with `!= 0`")
    if mask.shape != tuple(shape):
        raise ValueError(f"{name} has shape {mask.shape} but the images are {tuple(shape)} pixels (H, W)")
    return mask


#: Rec. 709 / sRGB luminance weights of linear RGB.
LUMINANCE_WEIGHTS = np.array([0.2126, 0.7152, 0.0722])


def luminance(image: np.ndarray) -> np.ndarray:
    """``(H, W)`` luminance of ``(H, W, 3)`` linear RGB; an ``(H, W)`` array is returned unchanged (float64).

    Raises
    ------
    ValueError
        For any other shape.
    """
    image = np.asarray(image, dtype=np.float64)
    if image.ndim == 2:
        return image
    if image.ndim != 3 or image.shape[-1] != 3:
        raise ValueError(f"expected an (H, W) or (H, W, 3) array, got shape {image.shape}")
    return image @ LUMINANCE_WEIGHTS


def require_channels(image: np.ndarray, channels: int, metric: str) -> None:
    """Raise ValueError unless a validated ``(H, W, C)`` image has ``channels`` channels."""
    if image.shape[2] != channels:
        raise ValueError(f"{metric} needs {channels}-channel (RGB) images, got {image.shape[2]} channels")


@dataclass(frozen=True)
class PixelValues:
    """Per-pixel values of a metric and the statistic that reduces the values a mask selects.

    Attributes
    ----------
    values
        ``(H, W)`` or ``(H, W, C)`` float64. For ``(H, W, C)`` every (pixel, channel) pair is one sample, so
        channels are weighted equally.
    statistic
        Maps the 1-D float64 array of selected samples (never empty) to the metric's result.
    valid
        ``(H, W)`` boolean: pixels where ``values`` is defined (``None``: all of them).
    """

    values: np.ndarray
    statistic: Callable[[np.ndarray], Any]
    valid: np.ndarray | None = None

    def samples(self, mask: np.ndarray | None) -> np.ndarray:
        """The samples of the pixels in ``mask`` (``None``: all) that are also valid, as a 1-D array."""
        selected = self.valid if mask is None else (mask if self.valid is None else mask & self.valid)
        if selected is None:
            return self.values.ravel()
        # The pixels' rows of an (H * W, C) view taken by index: the same samples in the same order as
        # values[selected], ten times faster (NumPy's boolean indexing of the leading axes goes value by value),
        # and np.take copies whole rows, three times faster again than indexing with the same indices.
        pixels = self.values.reshape(selected.size, -1)
        return np.take(pixels, np.flatnonzero(selected), axis=0).ravel()

    def reduce(self, mask: np.ndarray | None) -> Any:
        """The statistic over the selected samples, or ``None`` when the selection is empty."""
        samples = self.samples(mask)
        return self.statistic(samples) if samples.size else None

    def pixel_map(self) -> np.ndarray:
        """``(H, W)`` per-pixel values: the mean over channels of ``values``."""
        return self.values if self.values.ndim == 2 else self.values.mean(axis=-1)


def evaluate(
    prepare: Callable[..., PixelValues],
    image_true: np.ndarray,
    image_test: np.ndarray,
    *,
    mask: np.ndarray | None,
    full: bool = False,
    **options: Any,
) -> Any:
    """Validate the inputs, prepare the per-pixel values and reduce them over ``mask``.

    Returns
    -------
    result, or (result, ndarray)
        The statistic; with ``full`` also :meth:`PixelValues.pixel_map`.

    Raises
    ------
    ValueError
        For invalid images or mask (see :func:`check_pair`, :func:`check_mask`), or a mask that selects no
        pixel where the metric is defined.
    """
    true, test = check_pair(image_true, image_test)
    mask = check_mask(mask, true.shape[:2])
    if mask is not None and not mask.any():
        raise ValueError("mask selects no pixels")
    values = prepare(true, test, **options)
    result = values.reduce(mask)
    if result is None:
        raise ValueError("mask selects no pixels where this metric is defined")
    return (result, values.pixel_map()) if full else result


def reference_peak(true: np.ndarray, parameter: str) -> float:
    """The largest value of the reference, for metrics whose scale defaults to it.

    Raises
    ------
    ValueError
        If the reference has no positive value; ``parameter`` names the option to pass instead.
    """
    peak = float(true.max())
    if peak <= 0.0:
        raise ValueError(f"image_true has no positive value, so {parameter} cannot default to its peak; pass it")
    return peak
