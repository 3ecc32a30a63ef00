"""CIE L*a*b* of linear sRGB and the CIEDE2000 colour difference, per pixel in one float64 numba kernel.

colour-science's formulas (``RGB_to_XYZ`` with the sRGB matrix, ``XYZ_to_Lab`` with the sRGB whitepoint,
``delta_E_CIE2000``: Sharma et al. 2005), the tests' oracle, written out per pixel: colour-science evaluates
them on whole arrays in float64 with some thirty temporaries, five times slower on a 1920x1080 pair and with
some twenty times the pair's memory, and its import alone takes over a second.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from harness import kernel_cache
from harness.metrics._flip import by_bands

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)

#: Linear sRGB -> XYZ as colour-science's "sRGB" colourspace has it (IEC 61966-2-1, four decimals).
SRGB_TO_XYZ = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]])
#: The sRGB whitepoint (D65, CIE xy 0.3127, 0.3290) as XYZ with Y = 1.
_WHITE_X, _WHITE_Y = 0.3127, 0.3290
WHITE_XYZ = np.array([_WHITE_X / _WHITE_Y, 1.0, (1.0 - _WHITE_X - _WHITE_Y) / _WHITE_Y])
_M = tuple(tuple(float(v) for v in row) for row in SRGB_TO_XYZ)
_WHITE = tuple(float(v) for v in WHITE_XYZ)
_EPSILON_CIE = (24.0 / 116.0) ** 3
_KAPPA_SLOPE = 841.0 / 108.0
_25_TO_7 = 25.0**7


@nb.njit(cache=True, error_model="numpy", inline="always")
def _f(t):
    return t ** (1.0 / 3.0) if t > _EPSILON_CIE else _KAPPA_SLOPE * t + 16.0 / 116.0


@nb.njit(cache=True, error_model="numpy", inline="always")
def _lab(r, g, b):
    m = _M
    fx = _f((m[0][0] * r + m[0][1] * g + m[0][2] * b) / _WHITE[0])
    fy = _f((m[1][0] * r + m[1][1] * g + m[1][2] * b) / _WHITE[1])
    fz = _f((m[2][0] * r + m[2][1] * g + m[2][2] * b) / _WHITE[2])
    return 116.0 * fy - 16.0, 500.0 * (fx - fy), 200.0 * (fy - fz)


@nb.njit(cache=True, error_model="numpy", inline="always")
def _hue(b, a_prime):
    return 0.0 if b == 0.0 and a_prime == 0.0 else math.degrees(math.atan2(b, a_prime)) % 360.0


@nb.njit(cache=True, error_model="numpy", inline="always")
def _delta_e(l1, a1, b1, l2, a2, b2):
    c_bar_7 = ((math.hypot(a1, b1) + math.hypot(a2, b2)) / 2.0) ** 7
    g = 0.5 * (1.0 - math.sqrt(c_bar_7 / (c_bar_7 + _25_TO_7)))
    a1p, a2p = (1.0 + g) * a1, (1.0 + g) * a2
    c1p, c2p = math.hypot(a1p, b1), math.hypot(a2p, b2)
    h1p, h2p = _hue(b1, a1p), _hue(b2, a2p)
    chroma_product = c1p * c2p
    dh = h2p - h1p
    if chroma_product == 0.0:
        dh = 0.0
    elif dh > 180.0:
        dh -= 360.0
    elif dh < -180.0:
        dh += 360.0
    dl, dc = l2 - l1, c2p - c1p
    big_dh = 2.0 * math.sqrt(chroma_product) * math.sin(math.radians(dh / 2.0))
    l_bar, c_bar = (l1 + l2) / 2.0, (c1p + c2p) / 2.0
    h_sum = h1p + h2p
    if chroma_product == 0.0:
        h_bar = h_sum
    elif abs(h1p - h2p) <= 180.0:
        h_bar = h_sum / 2.0
    elif h_sum < 360.0:
        h_bar = (h_sum + 360.0) / 2.0
    else:
        h_bar = (h_sum - 360.0) / 2.0
    t = (1.0 - 0.17 * math.cos(math.radians(h_bar - 30.0)) + 0.24 * math.cos(math.radians(2.0 * h_bar))
         + 0.32 * math.cos(math.radians(3.0 * h_bar + 6.0)) - 0.20 * math.cos(math.radians(4.0 * h_bar - 63.0)))
    delta_theta = 30.0 * math.exp(-(((h_bar - 275.0) / 25.0) ** 2))
    c_bar_p_7 = c_bar**7
    r_c = 2.0 * math.sqrt(c_bar_p_7 / (c_bar_p_7 + _25_TO_7))
    l_bar_2 = (l_bar - 50.0) ** 2
    s_l = 1.0 + (0.015 * l_bar_2) / math.sqrt(20.0 + l_bar_2)
    s_c = 1.0 + 0.045 * c_bar
    s_h = 1.0 + 0.015 * c_bar * t
    r_t = -math.sin(math.radians(2.0 * delta_theta)) * r_c
    return math.sqrt((dl / s_l) ** 2 + (dc / s_c) ** 2 + (big_dh / s_h) ** 2 + r_t * (dc / s_c) * (big_dh / s_h))


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _delta_e_rows(y0, y1, true, test, out):
    for y in range(y0, y1):
        for x in range(true.shape[1]):
            l1, a1, b1 = _lab(true[y, x, 0], true[y, x, 1], true[y, x, 2])
            l2, a2, b2 = _lab(test[y, x, 0], test[y, x, 1], test[y, x, 2])
            out[y, x] = _delta_e(l1, a1, b1, l2, a2, b2)


@nb.njit(cache=True, error_model="numpy", nogil=True)
def _lab_rows(y0, y1, rgb, out):
    for y in range(y0, y1):
        for x in range(rgb.shape[1]):
            out[y, x, 0], out[y, x, 1], out[y, x, 2] = _lab(rgb[y, x, 0], rgb[y, x, 1], rgb[y, x, 2])


def linear_srgb_to_lab(rgb: np.ndarray) -> np.ndarray:
    """``(H, W, 3)`` float64 CIE L*a*b* of ``(H, W, 3)`` linear sRGB (see :mod:`harness.metrics.perceptual`)."""
    rgb = np.ascontiguousarray(rgb, dtype=np.float64)
    out = np.empty_like(rgb)
    by_bands(_lab_rows, rgb.shape[0], rgb.shape[1], rgb, out)
    return out


def delta_e_map(true: np.ndarray, test: np.ndarray) -> np.ndarray:
    """``(H, W)`` float64 CIEDE2000 difference of two ``(H, W, 3)`` linear sRGB images, pixel by pixel."""
    true, test = (np.ascontiguousarray(x, dtype=np.float64) for x in (true, test))
    out = np.empty(true.shape[:2])
    by_bands(_delta_e_rows, true.shape[0], true.shape[1], true, test, out)
    return out
