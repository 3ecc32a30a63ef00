"""Our FLIP (harness.metrics._flip) computes flip-evaluator's error maps, LDR and HDR, on images of every kind:
random, smooth, edges, a real render with its highlight, odd sizes smaller than the filters, another observer."""

import flip_evaluator
import numpy as np
import pytest

from harness.imageio import srgb_encode
from harness.metrics import _flip, perceptual

# The kernels do FLIP's float32 operations in FLIP's order, with the C library's exp and pow as FLIP's C++ does,
# so the maps agree bit for bit but for a few pixels in a million where the two compilers chose other
# instructions for one operation: at most 4 units in the last place measured on a 1920x1080 render. The
# tolerance is 16 of them at the top of the map's range [0, 1] (2**-20): a handful of float32 roundings, far
# below any difference between two renders (the README's FLIP values differ by 1e-3 and more).
FLIP_ATOL = 16 * 2.0**-24
# The mean of maps that agree to FLIP_ATOL per pixel agrees to it too.
MEAN_ATOL = FLIP_ATOL


def _images(kind: str, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """A linear RGB reference and a test image of ``kind``, both in [0, 1.5)."""
    rng = np.random.default_rng([*kind.encode(), *shape])
    height, width = shape
    if kind == "random":
        reference = rng.random((height, width, 3))
    elif kind == "smooth":
        y, x = np.mgrid[0:height, 0:width] / max(height, width)
        reference = np.stack([x, y, 0.5 * (x + y)], axis=-1) ** 2 + 0.05
    elif kind == "edges":
        reference = np.where((np.add.outer(np.arange(height) // 7, np.arange(width) // 5) % 2)[..., None] == 1,
                             np.array([0.9, 0.8, 0.2]), np.array([0.05, 0.1, 0.4]))
    else:
        raise ValueError(kind)
    test = np.clip(reference + 0.08 * rng.standard_normal(reference.shape), 0.0, None)
    return reference * 1.5, test * 1.5


def _render_pair() -> tuple[np.ndarray, np.ndarray]:
    """The bundled specular sphere (a black background, a bright highlight) against a blurred, dimmed copy."""
    from scipy.ndimage import uniform_filter

    from harness.bundled import CANONICAL_REFERENCES
    from harness.imageio import read_image

    reference, _ = read_image(CANONICAL_REFERENCES / "specular_sphere.exr")
    return reference, np.clip(0.9 * uniform_filter(reference, size=(3, 3, 1)), 0.0, None)  # no rounding below 0


def _oracle_ldr(reference, test, parameters=None):
    error_map, _, _ = flip_evaluator.evaluate(np.ascontiguousarray(reference, dtype=np.float32),
                                              np.ascontiguousarray(test, dtype=np.float32), "LDR",
                                              applyMagma=False, parameters=parameters or {})
    return error_map[..., 0]


def _oracle_hdr(reference, test, parameters):
    error_map, _, _ = flip_evaluator.evaluate(np.ascontiguousarray(reference, dtype=np.float32),
                                              np.ascontiguousarray(test, dtype=np.float32), "HDR",
                                              applyMagma=False, parameters=parameters)
    return error_map[..., 0]


def _assert_same_map(ours, theirs):
    assert ours.shape == theirs.shape
    assert np.abs(ours.astype(np.float64) - theirs).max() <= FLIP_ATOL
    assert abs(ours.mean(dtype=np.float64) - theirs.mean(dtype=np.float64)) <= MEAN_ATOL


CASES = [("random", (48, 64)), ("smooth", (40, 56)), ("edges", (37, 53)), ("random", (5, 7)), ("edges", (1, 30)),
         ("smooth", (19, 1))]


@pytest.mark.parametrize(("kind", "shape"), CASES)
def test_ldr_flip_map_is_flip_evaluators(kind, shape):
    reference, test = _images(kind, shape)
    _assert_same_map(_flip.ldr_flip(reference, test), _oracle_ldr(srgb_encode(reference), srgb_encode(test)))


@pytest.mark.parametrize(("kind", "shape"), CASES)
def test_hdr_flip_map_over_an_explicit_exposure_range_is_flip_evaluators(kind, shape):
    reference, test = (4.0 * x**2 for x in _images(kind, shape))
    exposures = {"startExposure": -3.5, "stopExposure": 1.25, "numExposures": 4}
    ours = _flip.hdr_flip(reference, test, start_exposure=-3.5, stop_exposure=1.25, num_exposures=4)
    _assert_same_map(ours, _oracle_hdr(reference, test, exposures))


@pytest.mark.parametrize("ppd", [12.5, 150.0])
def test_flip_maps_for_another_observer_are_flip_evaluators(ppd):
    reference, test = _images("edges", (45, 60))
    encoded = [srgb_encode(x) for x in (reference, test)]
    _assert_same_map(_flip.ldr_flip(reference, test, ppd=ppd), _oracle_ldr(*encoded, {"ppd": ppd}))
    ours = _flip.hdr_flip(reference, test, start_exposure=-1.0, stop_exposure=2.0, num_exposures=3, ppd=ppd)
    parameters = {"ppd": ppd, "startExposure": -1.0, "stopExposure": 2.0, "numExposures": 3}
    _assert_same_map(ours, _oracle_hdr(reference, test, parameters))


def test_flip_maps_of_a_real_render_with_its_highlight_are_flip_evaluators():
    reference, test = _render_pair()
    _, ldr_map = perceptual.flip(reference, test, full=True)
    _assert_same_map(ldr_map, _oracle_ldr(srgb_encode(reference), srgb_encode(test)))
    exposures = perceptual.hdr_exposures(reference)
    _, hdr_map = perceptual.flip_hdr(reference, test, full=True)
    _assert_same_map(hdr_map, _oracle_hdr(reference, test, {k: exposures[k] for k in perceptual.FLIP_EXPOSURE_KEYS}))


@pytest.mark.parametrize("kind", ["random", "smooth", "edges", "render"])
def test_exposure_range_is_the_one_flip_evaluator_computes(kind):
    reference = _render_pair()[0] if kind == "render" else 3.0 * _images(kind, (31, 43))[0] ** 3
    pixels = np.ascontiguousarray(reference, dtype=np.float32)
    used = flip_evaluator.evaluate(pixels, pixels, "HDR", applyMagma=False)[2]
    assert _flip.exposure_range(pixels.reshape(-1, 3)) == {k: used[k] for k in _flip.EXPOSURE_KEYS}


def test_default_observer_is_flip_evaluators():
    image = np.full((3, 3, 3), 0.5, dtype=np.float32)
    assert _flip.DEFAULT_PPD == flip_evaluator.evaluate(image, image, "LDR", applyMagma=False)[2]["ppd"]


def test_exposure_range_floors_a_tiny_median_luminance_as_flip_evaluator_does():
    pixels = np.array([[[1.0] * 3, [1e-9] * 3, [1e-9] * 3]], dtype=np.float32)
    used = flip_evaluator.evaluate(pixels, pixels, "HDR", applyMagma=False)[2]
    assert _flip.exposure_range(pixels.reshape(-1, 3)) == {k: used[k] for k in _flip.EXPOSURE_KEYS}


def test_exposure_range_refuses_a_reference_whose_brightest_luminance_is_below_the_floor():
    # flip-evaluator exits the process for it (its start would come after its stop).
    with pytest.raises(ValueError, match="below 2"):
        _flip.exposure_range(np.full((3, 3), 1e-8, dtype=np.float32))
