"""Perceptual metrics: SSIM (scikit-image), NVIDIA's FLIP and CIEDE2000.

Each one computes a per-pixel map and reports its mean over the mask, so a mask restricts *which pixels are
averaged*, never the neighbourhoods the maps are computed from (SSIM windows and FLIP filters see the whole
image).

FLIP is :mod:`harness.metrics._flip`, a float32 transcription of ``flip_evaluator`` (the tests' oracle) that is
an order of magnitude faster on two cores; CIEDE2000 is :mod:`harness.metrics._ciede2000`, colour-science's
formulas (the tests' oracle) per pixel.
"""

from __future__ import annotations

import numpy as np
from skimage.metrics import structural_similarity

from harness.metrics import _ciede2000, _flip
from harness.metrics._core import PixelValues, evaluate, luminance, reference_peak, require_channels

#: Side of SSIM's square window (scikit-image's default, as in Wang et al. 2004 with uniform weights).
SSIM_WINDOW = 7


def _mean(samples: np.ndarray) -> float:
    return float(samples.mean(dtype=np.float64))


def _flip_ppd(ppd: float | None) -> float:
    if ppd is None:
        return _flip.DEFAULT_PPD
    if not ppd > 0.0:
        raise ValueError(f"ppd (pixels per degree of visual angle) must be positive, got {ppd}")
    return float(ppd)


def _prepare_ssim(
    true: np.ndarray, test: np.ndarray, *, data_range: float | None = None, win_size: int = SSIM_WINDOW
) -> PixelValues:
    if data_range is None:
        data_range = reference_peak(true, "data_range")
    elif not data_range > 0.0:
        raise ValueError(f"data_range must be positive, got {data_range}")
    if win_size < 3 or win_size % 2 == 0:
        raise ValueError(f"win_size must be an odd integer >= 3, got {win_size}")
    if min(true.shape[:2]) < win_size:
        raise ValueError(f"images of {true.shape[:2]} pixels are smaller than the SSIM window (win_size={win_size})")
    _, ssim_map = structural_similarity(
        true, test, data_range=data_range, channel_axis=-1, win_size=win_size, full=True
    )
    # scikit-image averages only pixels at least half a window from the border; so do we.
    pad = (win_size - 1) // 2
    interior = np.zeros(true.shape[:2], dtype=bool)
    interior[pad : true.shape[0] - pad, pad : true.shape[1] - pad] = True
    return PixelValues(ssim_map, _mean, valid=interior)


def ssim(
    image_true: np.ndarray,
    image_test: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    full: bool = False,
    data_range: float | None = None,
    win_size: int = SSIM_WINDOW,
) -> float | tuple[float, np.ndarray]:
    """Mean structural similarity (1 = identical) via :func:`skimage.metrics.structural_similarity`.

    The call is ``structural_similarity(image_true, image_test, data_range=data_range, channel_axis=-1,
    win_size=win_size, full=True)`` on float64 images. The value is the mean of the returned SSIM map over the
    channels and over the masked pixels at least ``(win_size - 1) // 2`` from the border, which without a mask
    is exactly scikit-image's own mean SSIM.

    Parameters
    ----------
    image_true, image_test : ndarray
        ``(H, W)`` or ``(H, W, C)`` images, at least ``win_size`` pixels on each side.
    mask : ndarray of bool, optional
        ``(H, W)`` pixels to average over (default: all).
    full : bool
        Also return the ``(H, W)`` channel-mean SSIM map (border pixels included).
    data_range : float, optional
        The dynamic range in SSIM's constants. Default: the largest value of the whole reference.
    win_size : int
        Odd side of the sliding window.

    Raises
    ------
    ValueError
        For invalid inputs, images smaller than the window, or a mask with no pixel away from the border.
    """
    return evaluate(
        _prepare_ssim, image_true, image_test, mask=mask, full=full, data_range=data_range, win_size=win_size
    )


def _prepare_flip(
    true: np.ndarray, test: np.ndarray, *, exposure: float = 0.0, ppd: float | None = None
) -> PixelValues:
    require_channels(true, 3, "flip")
    if not np.isfinite(exposure):
        raise ValueError(f"exposure must be finite, got {exposure}")
    error_map = _flip.ldr_flip(true, test, exposure=exposure, ppd=_flip_ppd(ppd))
    return PixelValues(error_map.astype(np.float64), _mean)


def flip(
    image_true: np.ndarray,
    image_test: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    full: bool = False,
    exposure: float = 0.0,
    ppd: float | None = None,
) -> float | tuple[float, np.ndarray]:
    """Mean LDR-FLIP error (0 = identical, 1 = maximal) of the sRGB previews of two linear RGB images.

    Both images are scaled by ``2**exposure``, clipped to [0, 1] and sRGB-encoded as by
    :func:`harness.imageio.write_png_preview` (without its 8-bit rounding), then compared with
    LDR-FLIP as ``flip_evaluator.evaluate(reference, test, "LDR", inputsRGB=True, applyMagma=False,
    parameters={} or {"ppd": ppd})`` computes it (:func:`harness.metrics._flip.ldr_flip`, to float32 rounding);
    the value is the mean of the FLIP error map over the mask.

    Parameters
    ----------
    image_true, image_test : ndarray
        ``(H, W, 3)`` linear RGB.
    mask : ndarray of bool, optional
        ``(H, W)`` pixels to average over (default: all).
    full : bool
        Also return the ``(H, W)`` FLIP error map.
    exposure : float
        Exposure of the previews, in stops.
    ppd : float, optional
        Pixels per degree of visual angle; default FLIP's own (67 ppd: a 0.7 m wide 4K display at 0.7 m).

    Raises
    ------
    ValueError
        For invalid inputs or images without exactly 3 channels.
    """
    return evaluate(_prepare_flip, image_true, image_test, mask=mask, full=full, exposure=exposure, ppd=ppd)


def _prepare_flip_hdr(true: np.ndarray, test: np.ndarray, *, ppd: float | None = None) -> PixelValues:
    require_channels(true, 3, "flip_hdr")
    for name, image in (("image_true", true), ("image_test", test)):
        below_zero = image < 0
        if below_zero.any():  # counting the pixels reduces along the channels, twenty times slower
            negative = np.count_nonzero(below_zero.any(axis=-1))
            raise ValueError(f"{name} has negative values in {negative} pixels; HDR-FLIP needs radiance >= 0")
    exposures = hdr_exposures(true)
    error_map = _flip.hdr_flip(true, test, start_exposure=exposures["startExposure"],
                               stop_exposure=exposures["stopExposure"], num_exposures=exposures["numExposures"],
                               ppd=_flip_ppd(ppd))
    return PixelValues(error_map.astype(np.float64), _mean)


#: The parameters of FLIP's exposure range (``flip_evaluator.evaluate``'s ``parameters``).
FLIP_EXPOSURE_KEYS = _flip.EXPOSURE_KEYS


def hdr_exposures(image_true: np.ndarray) -> dict:
    """HDR-FLIP's exposure range for a reference, from the pixels that carry the image.

    FLIP starts at the exposure that maps the largest luminance to its tone mapper's top and stops at the one
    that maps the median there, one exposure per stop between. A background of exact zeros (a render's empty
    sky; most of every canonical scene) pulls the median to 0 and the stop to FLIP's floor of about 24 stops:
    some 20 extra exposures, each an overexposed view that costs as much as the useful ones (47 s instead of a
    few at 1024x768) and weighs in the error. The median is therefore taken over the pixels of non-zero
    luminance. The range itself is FLIP's own (:func:`harness.metrics._flip.exposure_range`), of the brightest
    pixel and twice the median one, whose largest and median luminance are those.

    Returns
    -------
    dict
        ``startExposure``, ``stopExposure`` (stops), ``numExposures`` (as FLIP's ``parameters`` take them)
        and ``pixels``: the number of non-black pixels the median is taken over.

    Raises
    ------
    ValueError
        If ``image_true`` is black everywhere (FLIP has no exposure range then, and aborts the process).
    """
    brightness = luminance(image_true).ravel()
    lit = np.flatnonzero(brightness > 0.0)
    if not lit.size:
        raise ValueError("image_true is black everywhere, so HDR-FLIP has no exposure range")
    values = brightness[lit]
    order = np.argpartition(values, [lit.size // 2, lit.size - 1])  # FLIP's median: the element at n/2
    # FLIP's float32 of the two pixels only (not of the whole image).
    pixels = np.asarray(image_true).reshape(-1, 3)[lit[order[[-1, lit.size // 2, lit.size // 2]]]]
    return {**_flip.exposure_range(pixels.astype(np.float32)), "pixels": int(lit.size)}


def flip_hdr(
    image_true: np.ndarray,
    image_test: np.ndarray,
    *,
    mask: np.ndarray | None = None,
    full: bool = False,
    ppd: float | None = None,
) -> float | tuple[float, np.ndarray]:
    """Mean HDR-FLIP error of two linear RGB images (FLIP tone-maps over the reference's exposure range).

    HDR-FLIP as ``flip_evaluator.evaluate(reference, test, "HDR", applyMagma=False, parameters=...)`` computes it
    on float32 copies (:func:`harness.metrics._flip.hdr_flip`, to float32 rounding), with ``{"ppd": ppd}`` if
    given and the exposure range of :func:`hdr_exposures` (FLIP's own, over the pixels that are not black); the
    value is the mean of its error map over the mask.

    Parameters
    ----------
    image_true, image_test : ndarray
        ``(H, W, 3)`` non-negative linear RGB; the reference must not be black everywhere.
    mask, full, ppd
        As for :func:`flip`.

    Raises
    ------
    ValueError
        For invalid inputs, negative values or an all-black reference.
    """
    return evaluate(_prepare_flip_hdr, image_true, image_test, mask=mask, full=full, ppd=ppd)


def linear_srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """CIE L*a*b* (D65) of ``(H, W, 3)`` linear sRGB values, with linear 1.0 as reference white (L* = 100).

    The conversion of ``colour.XYZ_to_Lab(colour.RGB_to_XYZ(rgb, "sRGB", apply_cctf_decoding=False),
    whitepoint)`` with the sRGB whitepoint (D65): colour-science's sRGB matrix, no decoding (the input is
    linear).
    """
    return _ciede2000.linear_srgb_to_lab(rgb)


def _prepare_delta_e(true: np.ndarray, test: np.ndarray) -> PixelValues:
    require_channels(true, 3, "delta_e")
    return PixelValues(_ciede2000.delta_e_map(true, test), _mean)


def delta_e(
    image_true: np.ndarray, image_test: np.ndarray, *, mask: np.ndarray | None = None, full: bool = False
) -> float | tuple[float, np.ndarray]:
    """Mean CIEDE2000 colour difference (as ``colour.difference.delta_E_CIE2000``) over the masked pixels.

    Colours are converted with :func:`linear_srgb_to_lab`. CIEDE2000 is calibrated for surface colours up to
    white; HDR values above 1 extrapolate L* beyond 100, so apply an exposure first where that matters.

    Parameters
    ----------
    image_true, image_test : ndarray
        ``(H, W, 3)`` linear sRGB.
    mask : ndarray of bool, optional
        ``(H, W)`` pixels to average over (default: all).
    full : bool
        Also return the ``(H, W)`` ΔE map.

    Raises
    ------
    ValueError
        For invalid inputs or images without exactly 3 channels.
    """
    return evaluate(_prepare_delta_e, image_true, image_test, mask=mask, full=full)


#: Metric name -> prepare function (see :mod:`harness.metrics._core`).
PREPARE = {
    "ssim": _prepare_ssim,
    "flip": _prepare_flip,
    "flip_hdr": _prepare_flip_hdr,
    "delta_e": _prepare_delta_e,
}
