"""Our CIEDE2000 and L*a*b* (harness.metrics._ciede2000) are colour-science's, pixel by pixel, on colours of every
kind: random, HDR beyond white, near grey (ill-defined hue), identical, opposite hues, and black."""

import colour
import numpy as np
import pytest
from numpy.testing import assert_allclose

from harness.metrics import perceptual

# The same float64 formulas, evaluated per pixel instead of on whole arrays: only the order of the roundings
# differs (hypot, degrees, the trigonometry). L*a*b* values here are at most a few hundred, so each rounding is
# below 300 * 2**-53 (3e-14), and CIEDE2000 weighs L*a*b* differences by factors of at most 1: 64 roundings bound
# the difference of the two, absolutely (relatively, a ΔE of 1e-6 between near-identical colours would not be).
ATOL = 64 * 300 * 2.0**-53


def _colours() -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(11)
    true = rng.random((64, 48, 3))
    test = np.clip(true + 0.05 * rng.standard_normal(true.shape), 0.0, None)
    true[:8] *= 6.0  # HDR, beyond white
    test[:8] *= 5.5
    grey = rng.random((8, 48, 1))
    true[8:16], test[8:16] = grey + 1e-9 * rng.random((8, 48, 3)), grey * 1.01  # hue nearly undefined
    test[16:24] = true[16:24]  # identical
    true[24:32], test[24:32] = [0.8, 0.1, 0.1], [0.1, 0.8, 0.8]  # opposite hues
    true[32:34], test[32:34] = 0.0, 0.0  # black
    test[34:36] = 0.0
    return true, test


def _render() -> tuple[np.ndarray, np.ndarray]:
    """The bundled specular sphere against a copy shifted by a pixel, sharpened highlight and edges included."""
    from harness.bundled import CANONICAL_REFERENCES
    from harness.imageio import read_image

    reference, _ = read_image(CANONICAL_REFERENCES / "specular_sphere.exr")
    return reference.astype(np.float64), np.roll(reference, 1, axis=1).astype(np.float64)


def _colour_lab(rgb):
    srgb = colour.RGB_COLOURSPACES["sRGB"]
    return colour.XYZ_to_Lab(colour.RGB_to_XYZ(rgb, srgb, apply_cctf_decoding=False), srgb.whitepoint)


def test_linear_srgb_to_lab_is_colour_sciences():
    true, _ = _colours()
    assert_allclose(perceptual.linear_srgb_to_lab(true), _colour_lab(true), rtol=0, atol=ATOL)


@pytest.mark.parametrize("images", [_colours, _render])
def test_delta_e_map_is_colour_sciences_ciede2000(images):
    true, test = images()
    expected = colour.difference.delta_E_CIE2000(_colour_lab(true), _colour_lab(test))
    value, pixel_map = perceptual.delta_e(true, test, full=True)
    assert_allclose(pixel_map, expected, rtol=0, atol=ATOL)
    assert (pixel_map[expected == 0] == 0).all()
    assert_allclose(value, expected.mean(), rtol=0, atol=ATOL)
