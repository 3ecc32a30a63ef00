"""NVIDIA's FLIP (LDR-FLIP and HDR-FLIP with the ACES tone mapper), reimplemented in float32 numba kernels.

A transcription of ``FLIP.h`` (flip-evaluator 1.7, the C++ code behind ``flip_evaluator.evaluate``, the tests'
oracle): the same constants, filters, colour pipeline (YCxCz, clamped linear RGB, CIELab, Hunt adjustment,
HyAB), edge and point features, exposures and tone mapping, with the operations in the same order in float32
and each filter's taps summed in the same order, so that the maps agree to float32 rounding. It is several times
faster than flip-evaluator on two cores (whose single-threaded loops filter pixel by pixel): every separable
filter here runs over whole rows, vectorised, in parallel.

Each kernel computes a band of rows; :func:`by_bands` calls it band after band, so that Python can run a signal
handler (Ctrl-C) between two bands, within a fraction of a second, however large the image.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from harness import kernel_cache, threads

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)

_F = np.float32
_PI = _F(3.14159265358979)
_PI_SQ = _F(_PI * _PI)
# FLIPConstants: colour-difference exponent, its knee and the share of the range below it, the feature
# filter's width (degrees) and the feature exponent.
_GQC, _GPC, _GPT, _GW, _GQF = _F(0.7), _F(0.4), _F(0.95), _F(0.082), _F(0.5)
# The contrast sensitivity functions' Gaussians (a1, b1 for Y, Cx, Cz; a2, b2 the second one of Cz).
_A1 = (_F(1.0), _F(1.0), _F(34.1))
_B1 = (_F(0.0047), _F(0.0053), _F(0.04))
_A2 = (_F(0.0), _F(0.0), _F(13.5))
_B2 = (_F(1.0e-5), _F(1.0e-5), _F(0.025))
# ACES (with FLIP's pre-exposure cancellation 0.6): (c² k0 + c k1 + k2) / (c² k3 + c k4 + k5).
_ACES = (_F(0.6) * _F(0.6) * _F(2.51), _F(0.6) * _F(0.03), _F(0.0), _F(0.6) * _F(0.6) * _F(2.43),
         _F(0.6) * _F(0.59), _F(0.14))
# D65 white and its inverse, as FLIP writes them.
_WHITE = (_F(0.950428545), _F(1.0), _F(1.088900371))
_INV_WHITE = (_F(1.052156925), _F(1.0), _F(0.918357670))
# Linear sRGB -> XYZ (FLIP's fractions) and back.
_RGB_TO_XYZ = (
    (_F(10135552.0) / _F(24577794.0), _F(8788810.0) / _F(24577794.0), _F(4435075.0) / _F(24577794.0)),
    (_F(2613072.0) / _F(12288897.0), _F(8788810.0) / _F(12288897.0), _F(887015.0) / _F(12288897.0)),
    (_F(1425312.0) / _F(73733382.0), _F(8788810.0) / _F(73733382.0), _F(70074185.0) / _F(73733382.0)),
)
_XYZ_TO_RGB = (
    (_F(3.241003275), _F(-1.537398934), _F(-0.498615861)),
    (_F(-0.969224334), _F(1.875930071), _F(0.041554224)),
    (_F(0.055639423), _F(-0.204011202), _F(1.057148933)),
)
_DELTA = _F(6.0) / _F(29.0)
_DELTA_CUBE = _DELTA * (_DELTA * _DELTA)
_LAB_FACTOR = _F(1.0) / (_F(3.0) * (_DELTA * _DELTA))
_LAB_TERM = _F(4.0) / _F(29.0)
_THIRD = _F(1.0) / _F(3.0)
# sRGB decoding, as FLIP writes it.
_SRGB_KNEE, _SRGB_SLOPE, _SRGB_OFFSET, _SRGB_SCALE, _SRGB_GAMMA = (_F(0.04045), _F(12.92), _F(0.055), _F(1.055),
                                                                   _F(2.4))
_ONE_OVER_116, _SIXTEEN_OVER_116 = _F(1.0) / _F(116.0), _F(16.0) / _F(116.0)
_SQRT_HALF = _F(1.0) / np.sqrt(_F(2.0))
_ZERO, _ONE, _TWO, _SIXTEEN, _HUNDRED_TH = _F(0.0), _F(1.0), _F(2.0), _F(16.0), _F(0.01)
_K116, _K500, _K200 = _F(116.0), _F(500.0), _F(200.0)

#: FLIP's default observer: 0.7 m from a 0.7 m wide 3840-pixel display, in pixels per degree (about 67).
DEFAULT_PPD = float(_F(0.7) * (_F(3840.0) / _F(0.7)) * (_PI / _F(180.0)))

#: HDR-FLIP's exposure range, as ``flip_evaluator.evaluate``'s ``parameters`` name it.
EXPOSURE_KEYS = ("startExposure", "stopExposure", "numExposures")

#: Pixels one kernel call computes at most: about 50 ms of work, the granularity of a Ctrl-C.
PIXELS_PER_CALL = 1 << 19


@nb.njit(cache=True, error_model="numpy", inline="always")
def _gaussian(x2, a, b):
    return a * np.sqrt(_PI / b) * np.exp(-_PI_SQ * x2 / b)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _gaussian_sqrt(x2, a, b):
    return np.sqrt(a * np.sqrt(_PI / b)) * np.exp(-_PI_SQ * x2 / b)


# The filters are built in numba as well: its float32 exp is the C library's, as FLIP's is (NumPy's own float32
# exp differs from it in the last bit for a third of the arguments, and the feature filters turn such a
# difference into one of 1e-5 in the map: a square root of sums that cancel).
@nb.njit(cache=True, error_model="numpy")
def spatial_filters(ppd):
    """``(4, width)`` float32 taps of FLIP's separated CSF filters: Y, Cx, and Cz's two Gaussians.

    The Cz filter is a sum of two Gaussians, so each is separated on its own (FLIP's separatedConvolutions.pdf)
    and the two filtered images are added."""
    largest_b = max(max(max(_B1[0], _B1[1]), max(_B1[2], _B2[0])), max(_B2[1], _B2[2]))
    radius = int(math.ceil(_F(3.0) * np.sqrt(largest_b / (_TWO * _PI_SQ)) * ppd))
    delta_x = _ONE / ppd
    taps = np.zeros((4, 2 * radius + 1), dtype=np.float32)
    sums = np.zeros(4, dtype=np.float32)
    for x in range(2 * radius + 1):
        ix = _F(x - radius) * delta_x
        ix2 = ix * ix
        taps[0, x] = _gaussian(ix2, _A1[0], _B1[0])
        taps[1, x] = _gaussian(ix2, _A1[1], _B1[1])
        taps[2, x] = _gaussian_sqrt(ix2, _A1[2], _B1[2])
        taps[3, x] = _gaussian_sqrt(ix2, _A2[2], _B2[2])
        for channel in range(4):
            sums[channel] += taps[channel, x]
    cz_norm = _ONE / np.sqrt(sums[2] * sums[2] + sums[3] * sums[3])
    for x in range(2 * radius + 1):
        taps[0, x] *= _ONE / sums[0]
        taps[1, x] *= _ONE / sums[1]
        taps[2, x] *= cz_norm
        taps[3, x] *= cz_norm
    return taps


@nb.njit(cache=True, error_model="numpy")
def feature_filter(ppd):
    """``(3, width)`` float32 taps of FLIP's feature filters: the Gaussian, its first and its second derivative
    (each normalised as FLIP does: the Gaussian sums to 1, each sign of a derivative to ±1)."""
    std_dev = _F(0.5) * _GW * ppd
    radius = int(math.ceil(_F(3.0) * std_dev))
    taps = np.zeros((3, 2 * radius + 1), dtype=np.float32)
    g_sum, dg_pos, dg_neg, ddg_pos, ddg_neg = _ZERO, _ZERO, _ZERO, _ZERO, _ZERO
    for x in range(2 * radius + 1):
        xx = _F(x - radius)
        g = np.exp(-(xx * xx) / (_TWO * std_dev * std_dev))
        g_sum += g
        dg = -xx * g
        if dg > _ZERO:
            dg_pos += dg
        else:
            dg_neg -= dg
        ddg = (xx * xx / (std_dev * std_dev) - _ONE) * g
        if ddg > _ZERO:
            ddg_pos += ddg
        else:
            ddg_neg -= ddg
        taps[0, x], taps[1, x], taps[2, x] = g, dg, ddg
    for x in range(2 * radius + 1):
        taps[0, x] /= g_sum
        taps[1, x] /= dg_pos if taps[1, x] > _ZERO else dg_neg
        taps[2, x] /= ddg_pos if taps[2, x] > _ZERO else ddg_neg
    return taps


@nb.njit(cache=True, error_model="numpy", inline="always")
def _rgb_to_xyz(r, g, b):
    m = _RGB_TO_XYZ
    return (m[0][0] * r + m[0][1] * g + m[0][2] * b, m[1][0] * r + m[1][1] * g + m[1][2] * b,
            m[2][0] * r + m[2][1] * g + m[2][2] * b)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _lab_f(t):
    return t ** _THIRD if t > _DELTA_CUBE else _LAB_FACTOR * t + _LAB_TERM


@nb.njit(cache=True, error_model="numpy", inline="always")
def _rgb_to_hunt_lab(r, g, b):
    """CIELab of linear RGB, with a* and b* scaled by the Hunt adjustment (0.01 L*)."""
    x, y, z = _rgb_to_xyz(r, g, b)
    fx, fy, fz = _lab_f(x * _INV_WHITE[0]), _lab_f(y * _INV_WHITE[1]), _lab_f(z * _INV_WHITE[2])
    lightness = _K116 * fy - _SIXTEEN
    return lightness, _HUNDRED_TH * lightness * (_K500 * (fx - fy)), _HUNDRED_TH * lightness * (_K200 * (fy - fz))


@nb.njit(cache=True, error_model="numpy", inline="always")
def _hyab(l1, a1, b1, l2, a2, b2):
    return np.abs(l1 - l2) + np.sqrt((a1 - a2) * (a1 - a2) + (b1 - b2) * (b1 - b2))


@nb.njit(cache=True, error_model="numpy", inline="always")
def _clamp01(v):
    return min(max(v, _ZERO), _ONE)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _aces(c):
    k = _ACES
    return ((c * c) * k[0] + c * k[1] + k[2]) / (c * c * k[3] + c * k[4] + k[5])


@nb.njit(cache=True, error_model="numpy", inline="always")
def _srgb_preview(linear, scale):
    """FLIP's linear value of the sRGB preview of ``linear * scale``: clipped to [0, 1], encoded in float64 (as
    harness.imageio.srgb_encode), rounded to float32 and decoded as FLIP decodes it."""
    v = min(max(linear * scale, 0.0), 1.0)
    encoded = _F(12.92 * v if v <= 0.0031308 else 1.055 * v ** (1.0 / 2.4) - 0.055)
    return encoded / _SRGB_SLOPE if encoded <= _SRGB_KNEE else ((encoded + _SRGB_OFFSET) / _SRGB_SCALE) ** _SRGB_GAMMA


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _to_ycxcz(y0, y1, rgb, hdr, exposure, out):
    """Rows ``y0:y1`` of ``out[3, H, W]``: YCxCz of the float64 linear ``rgb`` scaled by ``2**exposure`` and
    either tone mapped by ACES in float32 (HDR) or seen through its sRGB preview (LDR), then clamped to
    [0, 1]."""
    width = rgb.shape[1]
    hdr_scale, ldr_scale = _TWO ** _F(exposure), 2.0**exposure  # FLIP's exposure in float32, ours in float64
    for y in range(y0, y1):
        for x in range(width):
            if hdr:
                r, g, b = _F(rgb[y, x, 0]) * hdr_scale, _F(rgb[y, x, 1]) * hdr_scale, _F(rgb[y, x, 2]) * hdr_scale
                r, g, b = _aces(r), _aces(g), _aces(b)
            else:
                r = _srgb_preview(rgb[y, x, 0], ldr_scale)
                g = _srgb_preview(rgb[y, x, 1], ldr_scale)
                b = _srgb_preview(rgb[y, x, 2], ldr_scale)
            r, g, b = _clamp01(r), _clamp01(g), _clamp01(b)
            cx, cy, cz = _rgb_to_xyz(r, g, b)
            cx, cy, cz = cx * _INV_WHITE[0], cy * _INV_WHITE[1], cz * _INV_WHITE[2]
            out[0, y, x] = _K116 * cy - _SIXTEEN
            out[1, y, x] = _K500 * (cx - cy)
            out[2, y, x] = _K200 * (cy - cz)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _padded_row(plane, y, radius, normalise):
    width = plane.shape[1]
    row = np.empty(width + 2 * radius, dtype=np.float32)
    for x in range(width + 2 * radius):
        v = plane[y, min(max(x - radius, 0), width - 1)]
        row[x] = v * _ONE_OVER_116 + _SIXTEEN_OVER_116 if normalise else v
    return row


@nb.njit(cache=True, error_model="numpy", inline="always")
def _accumulate(acc, taps, row):
    """``acc[x] += taps[k] * row[x + k]`` for each tap in order: FLIP's sum over the taps, per pixel."""
    for k in range(taps.shape[0]):
        w = taps[k]
        for x in range(acc.shape[0]):
            acc[x] += w * row[x + k]


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _filter_x(y0, y1, ycxcz, spatial, feature, spatial_out, feature_out):
    """Rows ``y0:y1`` of the horizontal passes of one image's ``(3, H, W)`` YCxCz: ``spatial_out[4, H, W]``
    (Y, Cx, Cz by Cz's two Gaussians) and ``feature_out[3, H, W]`` (first and second derivative and Gaussian of
    Y normalised to [0, 1])."""
    width = ycxcz.shape[2]
    spatial_radius, feature_radius = spatial.shape[1] // 2, feature.shape[1] // 2
    for y in range(y0, y1):
        for channel, source in ((0, 0), (1, 1), (2, 2), (3, 2)):
            acc = np.zeros(width, dtype=np.float32)
            _accumulate(acc, spatial[channel], _padded_row(ycxcz[source], y, spatial_radius, False))
            spatial_out[channel, y] = acc
        row = _padded_row(ycxcz[0], y, feature_radius, True)
        for channel, taps in ((0, 1), (1, 2), (2, 0)):
            acc = np.zeros(width, dtype=np.float32)
            _accumulate(acc, feature[taps], row)
            feature_out[channel, y] = acc


@nb.njit(cache=True, error_model="numpy", inline="always")
def _filter_y(acc, taps, plane, y):
    """``acc[x] += taps[k] * plane[clamp(y + k - radius), x]`` for each tap in order."""
    radius, height = taps.shape[0] // 2, plane.shape[0]
    for k in range(taps.shape[0]):
        w, row = taps[k], plane[min(max(y + k - radius, 0), height - 1)]
        for x in range(acc.shape[0]):
            acc[x] += w * row[x]


@nb.njit(cache=True, error_model="numpy", inline="always")
def _filtered_lab(s, x):
    """Hunt-adjusted CIELab of the CSF-filtered YCxCz ``s[:, x]``, clamped to [0, 1] in linear RGB as FLIP does."""
    fy = (s[0, x] + _SIXTEEN) / _K116
    fx, fz = fy + s[1, x] / _K500, fy - (s[2, x] + s[3, x]) / _K200
    cx, cy, cz = fx * _WHITE[0], fy * _WHITE[1], fz * _WHITE[2]
    m = _XYZ_TO_RGB
    r = _clamp01(m[0][0] * cx + m[0][1] * cy + m[0][2] * cz)
    g = _clamp01(m[1][0] * cx + m[1][1] * cy + m[1][2] * cz)
    b = _clamp01(m[2][0] * cx + m[2][1] * cy + m[2][2] * cz)
    return _rgb_to_hunt_lab(r, g, b)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _colour_difference(y0, y1, spatial_ref, spatial_test, spatial, out):
    """Rows ``y0:y1`` of ``out[H, W]``: the vertical CSF passes of both images, then FLIP's colour difference."""
    width = out.shape[1]
    l1, a1, b1 = _rgb_to_hunt_lab(_ZERO, _ONE, _ZERO)
    l2, a2, b2 = _rgb_to_hunt_lab(_ZERO, _ZERO, _ONE)
    cmax = _hyab(l1, a1, b1, l2, a2, b2) ** _GQC  # green to blue: the largest difference
    pccmax = _GPC * cmax
    for y in range(y0, y1):
        ref = np.zeros((4, width), dtype=np.float32)
        test = np.zeros((4, width), dtype=np.float32)
        for channel in range(4):
            _filter_y(ref[channel], spatial[channel], spatial_ref[channel], y)
            _filter_y(test[channel], spatial[channel], spatial_test[channel], y)
        for x in range(width):
            lr, ar, br = _filtered_lab(ref, x)
            lt, at, bt = _filtered_lab(test, x)
            difference = _hyab(lr, ar, br, lt, at, bt) ** _GQC
            if difference < pccmax:
                difference *= _GPT / pccmax
            else:
                difference = _GPT + ((difference - pccmax) / (cmax - pccmax)) * (_ONE - _GPT)
            out[y, x] = difference


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _feature_error(y0, y1, feature_ref, feature_test, feature, error):
    """Rows ``y0:y1`` of ``error[H, W]`` (holding the colour difference): the vertical feature passes of both
    images, the edge and point difference, and FLIP's error ``colour ** (1 - feature)`` in its place."""
    width = error.shape[1]
    for y in range(y0, y1):
        sums = np.zeros((8, width), dtype=np.float32)  # dx, ddx, dy, ddy of the reference, then of the test
        for image, planes in ((0, feature_ref), (1, feature_test)):
            _filter_y(sums[4 * image], feature[0], planes[0], y)
            _filter_y(sums[4 * image + 1], feature[0], planes[1], y)
            _filter_y(sums[4 * image + 2], feature[1], planes[2], y)
            _filter_y(sums[4 * image + 3], feature[2], planes[2], y)
        for x in range(width):
            dx_r, ddx_r, dy_r, ddy_r = sums[0, x], sums[1, x], sums[2, x], sums[3, x]
            dx_t, ddx_t, dy_t, ddy_t = sums[4, x], sums[5, x], sums[6, x], sums[7, x]
            edge = np.abs(np.sqrt(dx_r * dx_r + dy_r * dy_r) - np.sqrt(dx_t * dx_t + dy_t * dy_t))
            point = np.abs(np.sqrt(ddx_r * ddx_r + ddy_r * ddy_r) - np.sqrt(ddx_t * ddx_t + ddy_t * ddy_t))
            feature_difference = (_SQRT_HALF * max(edge, point)) ** _GQF
            error[y, x] = error[y, x] ** (_ONE - feature_difference)


def by_bands(kernel, height: int, width: int, *args) -> None:
    """``kernel(y0, y1, *args)`` over every row, on the threads of :func:`harness.threads.run`, band after band of
    at most :data:`PIXELS_PER_CALL` pixels: a signal's handler runs between two bands."""
    rows = max(1, PIXELS_PER_CALL // max(width, 1))
    for y0 in range(0, height, rows):
        threads.run(kernel, min(rows, height - y0), *args, first=y0)


def _ldr_flip(reference: np.ndarray, test: np.ndarray, *, exposure: float, hdr: bool, ppd: float) -> np.ndarray:
    height, width = reference.shape[:2]
    spatial, feature = spatial_filters(_F(ppd)), feature_filter(_F(ppd))
    spatial_planes = np.empty((2, 4, height, width), dtype=np.float32)
    feature_planes = np.empty((2, 3, height, width), dtype=np.float32)
    ycxcz = np.empty((3, height, width), dtype=np.float32)
    for image, rgb in enumerate((reference, test)):
        by_bands(_to_ycxcz, height, width, rgb, hdr, float(exposure), ycxcz)
        by_bands(_filter_x, height, width, ycxcz, spatial, feature, spatial_planes[image], feature_planes[image])
    del ycxcz
    error = np.empty((height, width), dtype=np.float32)
    by_bands(_colour_difference, height, width, spatial_planes[0], spatial_planes[1], spatial, error)
    del spatial_planes
    by_bands(_feature_error, height, width, feature_planes[0], feature_planes[1], feature, error)
    return error


def ldr_flip(reference: np.ndarray, test: np.ndarray, *, exposure: float = 0.0, ppd: float = DEFAULT_PPD
             ) -> np.ndarray:
    """``(H, W)`` float32 LDR-FLIP error map of the sRGB previews of two ``(H, W, 3)`` linear RGB images scaled by
    ``2**exposure`` (clipped to [0, 1] and encoded as :func:`harness.imageio.srgb_encode` encodes them, then
    rounded to float32): ``flip_evaluator.evaluate(preview_reference, preview_test, "LDR", applyMagma=False,
    parameters={"ppd": ppd})``'s map."""
    reference, test = (np.ascontiguousarray(x, dtype=np.float64) for x in (reference, test))
    return _ldr_flip(reference, test, exposure=exposure, hdr=False, ppd=ppd)


def hdr_flip(reference: np.ndarray, test: np.ndarray, *, start_exposure: float, stop_exposure: float,
             num_exposures: int, ppd: float = DEFAULT_PPD) -> np.ndarray:
    """``(H, W)`` float32 HDR-FLIP error map of two ``(H, W, 3)`` linear RGB images: the largest LDR-FLIP error
    over the exposures, each image exposed, tone mapped by ACES and clamped; ``flip_evaluator.evaluate(reference,
    test, "HDR", applyMagma=False, parameters={"startExposure": ..., "stopExposure": ..., "numExposures": ...})``'s
    map (with ``"ppd": ppd``)."""
    reference, test = (np.ascontiguousarray(x, dtype=np.float64) for x in (reference, test))
    start, stop = _F(start_exposure), _F(stop_exposure)
    step = (stop - start) / _F(num_exposures - 1)
    error = np.zeros(reference.shape[:2], dtype=np.float32)
    for i in range(num_exposures):
        exposed = _ldr_flip(reference, test, exposure=float(start + _F(i) * step), hdr=True, ppd=ppd)
        np.maximum(error, exposed, out=error)
    return error


def exposure_range(pixels: np.ndarray) -> dict:
    """FLIP's exposure range (ACES) for a reference of these ``(N, 3)`` linear RGB pixels: the start maps the
    largest luminance to where ACES reaches 0.85, the stop maps the median one (the element at N/2, floored at
    float32's epsilon as flip-evaluator 1.7 floors it) there; one exposure per stop, at least 2 (FLIP's
    ``computeExposures``).

    Raises
    ------
    ValueError
        If the range would start after it stops (a largest luminance below 2**-23), which FLIP refuses."""
    k = _ACES
    t = _F(0.85)
    a, b, c = k[0] - t * k[3], k[1] - t * k[4], k[2] - t * k[5]
    d1 = _F(-0.5) * (b / a)
    x_max = d1 + np.sqrt((d1 * d1) - (c / a))
    rgb = np.asarray(pixels, dtype=np.float32)
    luminances = _F(0.2126) * rgb[:, 0] + _F(0.7152) * rgb[:, 1] + _F(0.0722) * rgb[:, 2]
    largest = luminances.max()
    median = max(np.partition(luminances, luminances.size // 2)[luminances.size // 2], np.finfo(np.float32).eps)
    # log2 in double, rounded to float: C++'s log2 of a float, correctly rounded.
    start, stop = (_F(np.log2(np.float64(x_max / y))) for y in (largest, median))
    if start > stop:
        raise ValueError(f"the largest luminance, {float(largest):.3g}, is below 2**-23: HDR-FLIP has no exposure "
                         "range (its start would come after its stop)")
    count = int(max(_F(2.0), np.ceil(stop - start)))
    return dict(zip(EXPOSURE_KEYS, (float(start), float(stop), count), strict=True))
