"""SSIM, FLIP and CIEDE2000 agree with direct calls of the libraries they wrap, and with known values."""

import colour
import flip_evaluator
import numpy as np
import pytest
from numpy.testing import assert_allclose
from skimage.metrics import structural_similarity

from harness.imageio import srgb_encode
from harness.metrics import perceptual

# Same computation, only the float64 summation order differs.
SAME_SUM_RTOL = 1e-12
# FLIP computes in float32 and returns a float32 map; our mean of that map is float64.
FLIP_RTOL = 1e-6


@pytest.fixture(scope="module")
def pair():
    rng = np.random.default_rng(7)
    true = rng.random((24, 20, 3)) * 1.5
    test = np.clip(true + 0.1 * rng.standard_normal(true.shape), 0, None)
    return true, test


@pytest.fixture(scope="module")
def mask():
    return np.random.default_rng(8).random((24, 20)) < 0.4


def test_ssim_equals_a_direct_skimage_call(pair):
    true, test = pair
    expected = structural_similarity(true, test, data_range=true.max(), channel_axis=-1)
    assert_allclose(perceptual.ssim(true, test), expected, rtol=SAME_SUM_RTOL)
    assert_allclose(
        perceptual.ssim(true, test, data_range=3.0, win_size=5),
        structural_similarity(true, test, data_range=3.0, channel_axis=-1, win_size=5),
        rtol=SAME_SUM_RTOL,
    )


def test_masked_ssim_averages_the_skimage_map_over_the_mask_away_from_the_border(pair, mask):
    true, test = pair
    _, ssim_map = structural_similarity(true, test, data_range=true.max(), channel_axis=-1, full=True)
    inside = mask.copy()
    inside[:3], inside[-3:], inside[:, :3], inside[:, -3:] = False, False, False, False
    value, pixel_map = perceptual.ssim(true, test, mask=mask, full=True)
    assert_allclose(value, ssim_map[inside].mean(), rtol=SAME_SUM_RTOL)
    assert_allclose(pixel_map, ssim_map.mean(axis=-1), rtol=SAME_SUM_RTOL)


def test_ssim_of_identical_images_is_one(pair):
    assert perceptual.ssim(pair[0], pair[0]) == pytest.approx(1.0, abs=1e-12)


def test_ssim_rejects_images_smaller_than_its_window_and_masks_inside_the_border(pair):
    with pytest.raises(ValueError, match="smaller than the SSIM window"):
        perceptual.ssim(np.ones((5, 5, 3)), np.ones((5, 5, 3)))
    border_only = np.zeros((24, 20), dtype=bool)
    border_only[0] = True
    with pytest.raises(ValueError, match="no pixels where this metric is defined"):
        perceptual.ssim(*pair, mask=border_only)


def _direct_flip(reference, test, mode):
    error_map, mean, _ = flip_evaluator.evaluate(
        reference.astype(np.float32), test.astype(np.float32), mode, applyMagma=False, parameters={}
    )
    return error_map[..., 0], mean


def test_flip_equals_a_direct_ldr_flip_call_on_the_srgb_previews(pair, mask):
    true, test = pair
    error_map, mean = _direct_flip(srgb_encode(true), srgb_encode(test), "LDR")
    assert_allclose(perceptual.flip(true, test), mean, rtol=FLIP_RTOL)
    value, pixel_map = perceptual.flip(true, test, mask=mask, full=True)
    assert_allclose(value, error_map[mask].astype(np.float64).mean(), rtol=FLIP_RTOL)
    assert_allclose(pixel_map, error_map, rtol=0)


def test_flip_exposure_scales_the_linear_images_before_encoding(pair):
    true, test = pair
    _, mean = _direct_flip(srgb_encode(true * 0.25), srgb_encode(test * 0.25), "LDR")
    assert_allclose(perceptual.flip(true, test, exposure=-2.0), mean, rtol=FLIP_RTOL)


def test_flip_hdr_equals_a_direct_hdr_flip_call(pair, mask):
    true, test = pair
    error_map, mean = _direct_flip(true, test, "HDR")
    assert_allclose(perceptual.flip_hdr(true, test), mean, rtol=FLIP_RTOL)
    assert_allclose(perceptual.flip_hdr(true, test, mask=mask), error_map[mask].mean(), rtol=FLIP_RTOL)


def _flip_own_exposures(image):
    """The exposure range FLIP computes itself for ``image``."""
    image = np.ascontiguousarray(image, dtype=np.float32)
    used = flip_evaluator.evaluate(image, image, "HDR", applyMagma=False)[2]
    return {k: v for k, v in used.items() if k in perceptual.FLIP_EXPOSURE_KEYS}


def test_hdr_flip_takes_its_exposure_range_from_the_pixels_that_are_not_black(pair):
    """On a black background the range is FLIP's own for the lit pixels alone, not one stretched to FLIP's
    floor by a median of 0; the error map is FLIP's over that range."""
    true, test = pair
    framed_true, framed_test = (np.zeros((60, 40, 3)) for _ in range(2))
    framed_true[5:29, 7:27], framed_test[5:29, 7:27] = true, test  # 480 lit pixels of 2400
    exposures = perceptual.hdr_exposures(framed_true)
    lit_alone = _flip_own_exposures(true.reshape(1, -1, 3))
    assert {k: exposures[k] for k in lit_alone} == lit_alone and exposures["pixels"] == true.shape[0] * true.shape[1]
    assert _flip_own_exposures(framed_true)["numExposures"] > exposures["numExposures"]  # FLIP's own, stretched
    expected, _, _ = flip_evaluator.evaluate(framed_true.astype(np.float32), framed_test.astype(np.float32), "HDR",
                                             applyMagma=False, computeMeanError=False, parameters=lit_alone)
    assert_allclose(perceptual.flip_hdr(framed_true, framed_test), expected[..., 0].mean(), rtol=FLIP_RTOL)


def test_flip_of_identical_images_is_zero(pair):
    assert perceptual.flip(pair[0], pair[0]) == 0.0
    assert perceptual.flip_hdr(pair[0], pair[0]) == 0.0


def test_flip_hdr_rejects_negative_radiance_and_a_black_reference(pair):
    true, test = pair
    with pytest.raises(ValueError, match="image_test has negative values in 1 pixels"):
        perceptual.flip_hdr(true, np.where(np.arange(test.size).reshape(test.shape) == 0, -1.0, test))
    with pytest.raises(ValueError, match="black everywhere"):
        perceptual.flip_hdr(np.zeros_like(true), test)


@pytest.mark.parametrize("metric", [perceptual.flip, perceptual.flip_hdr, perceptual.delta_e])
def test_colour_metrics_need_three_channels(metric):
    grey = np.ones((8, 8))
    with pytest.raises(ValueError, match="needs 3-channel"):
        metric(grey, grey)


def test_delta_e_equals_a_direct_colour_call_on_one_pixel():
    reference, test = np.array([0.2, 0.5, 0.1]), np.array([0.25, 0.4, 0.15])
    lab = [colour.XYZ_to_Lab(colour.RGB_to_XYZ(rgb, "sRGB")) for rgb in (reference, test)]
    expected = colour.difference.delta_E_CIE2000(*lab)
    assert_allclose(perceptual.delta_e(reference[None, None], test[None, None]), expected, rtol=SAME_SUM_RTOL)


def test_delta_e_of_white_against_black_is_100_and_of_identical_images_is_0(pair):
    white, black = np.ones((1, 1, 3)), np.zeros((1, 1, 3))
    # Only L* differs (100 vs 0); colour's sRGB matrix rounds white's L* to 100 within 1e-5.
    assert perceptual.delta_e(white, black) == pytest.approx(100.0, abs=1e-5)
    assert perceptual.delta_e(pair[0], pair[0]) == 0.0


def test_delta_e_full_map_averaged_over_the_mask_is_the_value(pair, mask):
    value, pixel_map = perceptual.delta_e(*pair, mask=mask, full=True)
    assert_allclose(value, pixel_map[mask].mean(), rtol=SAME_SUM_RTOL)


def test_the_readmes_hdr_flip_exposure_counts_on_the_specular_sphere():
    """README (`harness compare`): 3 exposures over the lit pixels, 24 over the whole image with its black
    background."""
    from harness.bundled import CANONICAL_REFERENCES
    from harness.imageio import read_image

    reference, _ = read_image(CANONICAL_REFERENCES / "specular_sphere.exr")
    assert perceptual.hdr_exposures(reference)["numExposures"] == 3
    assert _flip_own_exposures(reference)["numExposures"] == 24
