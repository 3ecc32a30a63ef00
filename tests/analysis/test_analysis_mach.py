"""Mach bands: zero where intensity is smooth, one unit per kink, and larger for Gouraud than Phong."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.analysis.mach import (
    Viewing,
    band_response,
    edge_crossings,
    gradient_jump,
    mach_measures,
    value_jump,
)
from harness.analysis.polygons import polygon_map
from harness.mitsuba.render import render_scene
from harness.raster import render
from harness.scene import load_scene

#: Sums of a few float64 values of order 1: rounding stays far below this.
FLOAT64_ATOL = 1e-12
HEIGHT, WIDTH = 24, 160


def _column_image(profile: np.ndarray) -> np.ndarray:
    """An (H, W) image whose every row is ``profile`` (W,)."""
    return np.tile(profile, (HEIGHT, 1))


def _kinked_profile(kinks: int, slope: float = 0.002, kink: float = 0.004):
    """A row profile, linear between ``kinks`` equally spaced boundaries where the slope alternately rises
    and falls by ``kink`` per pixel; the boundaries lie between pixel centres (at integer x). Returns
    (profile, face label per column)."""
    boundaries = np.linspace(0, WIDTH, kinks + 2)[1:-1].round()
    centres = np.arange(WIDTH) + 0.5
    face = np.searchsorted(boundaries, centres)
    knots = np.concatenate([[0.0], boundaries, [WIDTH]])
    slope_per_face = slope + kink * (np.arange(kinks + 1) % 2)
    knot_values = 0.2 + np.concatenate([[0.0], np.cumsum(slope_per_face * np.diff(knots))])
    return np.interp(centres, knots, knot_values), face


def _lightness_to_luminance(lightness: np.ndarray) -> np.ndarray:
    """Inverse of CIE L* for L* > 8 (the cube-root branch)."""
    return ((lightness + 16.0) / 116.0) ** 3


def test_gradient_and_value_jumps_are_zero_on_a_linear_ramp():
    rows, cols = np.mgrid[0:HEIGHT, 0:WIDTH]
    ramp = 0.1 + 0.003 * cols + 0.002 * rows
    face = (rows // 5) * 100 + cols // 7  # blocks: crossings along rows and along columns
    crossings = edge_crossings(face)
    assert len(crossings) > 0 and set(crossings.axis.tolist()) == {0, 1}
    np.testing.assert_allclose(gradient_jump(ramp, crossings), 0.0, atol=FLOAT64_ATOL)
    np.testing.assert_allclose(value_jump(ramp, crossings), 0.0, atol=FLOAT64_ATOL)


def test_band_response_is_zero_for_a_lightness_ramp():
    # A balanced centre-surround filter annihilates linear functions; only the replicated border differs.
    viewing = Viewing()
    cols = np.arange(WIDTH, dtype=float)
    ramp = _column_image(_lightness_to_luminance(30.0 + 0.25 * cols))
    uniform = _column_image(np.full(WIDTH, _lightness_to_luminance(50.0)))
    response = band_response(ramp, uniform, np.ones((HEIGHT, WIDTH), dtype=bool), viewing)
    reach = math.ceil(4.0 * viewing.surround_sigma_px)  # kernels are cut at 4 σ
    np.testing.assert_allclose(response[:, reach:-reach], 0.0, atol=1e-9)  # lightness values are ~50


def test_mach_measures_of_the_reference_against_itself_are_zero(scenes_dir):
    scene = load_scene(scenes_dir / "mach_cylinder.toml")
    reference = render_scene(scene)
    polygons = polygon_map(scene)
    valid = polygons.agrees_with(reference.aovs["object_id"])
    crossings = edge_crossings(polygons.face, valid=valid, adjacent=polygons.adjacent)
    measures = mach_measures(reference.rgb, reference.rgb, crossings, valid)
    assert measures["gradient_jump"]["count"] == len(crossings) > 100
    for key in ("gradient_jump", "value_jump", "band"):
        assert measures[key]["max"] == 0.0
    assert measures["gradient_jump_reference"]["max"] > 0  # the curved surface itself is not flat


def test_gradient_jump_is_the_kink_at_every_crossing():
    kink = 0.004
    profile, face = _kinked_profile(3, kink=kink)
    crossings = edge_crossings(_column_image(face))
    assert len(crossings) == 3 * HEIGHT and (crossings.axis == 1).all()
    jumps = gradient_jump(_column_image(profile), crossings)
    np.testing.assert_allclose(np.abs(jumps), kink, atol=FLOAT64_ATOL)
    np.testing.assert_allclose(value_jump(_column_image(profile), crossings), 0.0, atol=FLOAT64_ATOL)


def test_mach_strength_grows_with_the_number_of_kinks():
    # Same kink magnitude, more kinks: the mean jump stays the kink, totals grow with the count.
    # (Cylinders of more facets would not do: their kinks shrink as the facets multiply.)
    kink = 0.004
    measured = []
    for kinks in (1, 2, 4, 8):
        profile, face = _kinked_profile(kinks, kink=kink)
        straight = np.linspace(profile[0], profile[-1], WIDTH)  # the smooth "reference"
        face_image = _column_image(face)
        crossings = edge_crossings(face_image)
        measures = mach_measures(_column_image(profile), _column_image(straight), crossings,
                                 np.ones(face_image.shape, dtype=bool))
        np.testing.assert_allclose(measures["gradient_jump"]["mean"], kink, rtol=1e-9)
        np.testing.assert_allclose(measures["gradient_jump"]["sum"], kinks * HEIGHT * kink, rtol=1e-9)
        measured.append(measures["band"]["sum"])
    assert np.all(np.diff(measured) > 0)


@pytest.fixture(scope="module")
def mach_cylinder_measures():
    from pathlib import Path

    scene = load_scene(Path(__file__).resolve().parents[2] / "scenes" / "mach_cylinder.toml")
    reference = render_scene(scene)
    renders = {shading: render(scene, shading=shading) for shading in ("flat", "gouraud", "phong")}
    polygons = polygon_map(scene)
    object_ids = [reference.aovs["object_id"], *(r.aovs["object_id"] for r in renders.values())]
    valid = polygons.agrees_with(*object_ids)
    crossings = edge_crossings(polygons.face, valid=valid, adjacent=polygons.adjacent)
    return {name: mach_measures(r.rgb, reference.rgb, crossings, valid) for name, r in renders.items()}


def test_gouraud_mach_bands_exceed_phong_on_mach_cylinder(mach_cylinder_measures):
    gouraud, phong = mach_cylinder_measures["gouraud"], mach_cylinder_measures["phong"]
    assert gouraud["gradient_jump"]["mean"] > phong["gradient_jump"]["mean"]
    assert gouraud["band"]["mean"] > phong["band"]["mean"]


def test_flat_shading_jumps_in_value_where_gouraud_is_continuous(mach_cylinder_measures):
    # Gouraud's value jump is only its kink seen off-centre (at most half the gradient jump).
    flat, gouraud = mach_cylinder_measures["flat"], mach_cylinder_measures["gouraud"]
    assert flat["value_jump"]["mean"] > 10 * gouraud["value_jump"]["mean"]
    assert gouraud["value_jump"]["max"] <= 0.5 * gouraud["gradient_jump"]["max"]


def test_viewing_sigmas_follow_from_radius_and_pixels_per_degree():
    viewing = Viewing(pixels_per_degree=67.0, centre_arcmin=3.0, surround_arcmin=6.5)
    np.testing.assert_allclose(viewing.centre_sigma_px, 3.0 / 60.0 * 67.0 / math.sqrt(2.0), rtol=1e-15)
    np.testing.assert_allclose(viewing.surround_sigma_px, 6.5 / 60.0 * 67.0 / math.sqrt(2.0), rtol=1e-15)


@pytest.mark.parametrize(("kwargs", "name"), [({"pixels_per_degree": 0.0}, "pixels_per_degree"),
                                              ({"centre_arcmin": -1.0}, "centre_arcmin"),
                                              ({"surround_arcmin": 2.0}, "surround_arcmin")])
def test_viewing_rejects_bad_parameters(kwargs, name):
    with pytest.raises(ValueError, match=name):
        Viewing(**kwargs)


def test_edge_crossings_rejects_a_mask_of_another_shape():
    with pytest.raises(ValueError, match="valid"):
        edge_crossings(np.zeros((4, 5), dtype=int), valid=np.ones((5, 4), dtype=bool))


def test_band_response_needs_a_common_pixel():
    image = np.zeros((8, 8, 3))
    with pytest.raises(ValueError, match="valid"):
        band_response(image, image, np.zeros((8, 8), dtype=bool))


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_the_readmes_mach_table_is_what_the_analysis_measures(mach_cylinder_measures, shading):
    from readme_support import assert_near, stated

    measures = mach_cylinder_measures[shading]
    label = {"flat": "flat", "gouraud": "Gouraud", "phong": "Phong"}[shading]
    jump, band_mean, band_max = stated(rf"\| {label} \| ([\d.]+)(?: \(value jump [\d.]+\))? \| ([\d.]+) \| ([\d.]+) \|")
    assert_near(float(jump), measures["gradient_jump"]["mean"])
    assert_near(float(band_mean), measures["band"]["mean"])
    assert_near(float(band_max), measures["band"]["max"])
    if shading == "flat":
        value_jump = stated(r"\| flat \| [\d.]+ \(value jump ([\d.]+)\)")[0]
        assert_near(float(value_jump), measures["value_jump"]["mean"])
