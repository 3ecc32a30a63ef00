"""Exact answers at the extremes, in every backend: the cases where the right value is known in closed form.

The rasterizer's kernel runs at chosen points in float32 and float64; Mitsuba's ``phong_integrator`` on
camera rays aimed at them. Each closed form must lie in the error model's interval at those points (so the
model is right about it) and so must each backend's value (:func:`assert_in_model`).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from environment_support import require_llvm

from harness.scene import loads
from harness.scene import model as m
from harness.shading import error_model as E
from harness.stability.backends import mitsuba_terms, oracle_terms, raster_terms
from harness.stability.cases import PLANE, directional, point, scene_text, spot
from harness.stability.cases import PRECISIONS as MODELS

F32_MAX = float(np.finfo(np.float32).max)
PRECISIONS = ("float32", "float64")


def raster(scene_toml: str, points, precision: str) -> np.ndarray:
    """The kernel's terms (N, 3, 3) at points of the plane z = 0, checked against the error model there."""
    scene = loads(scene_toml)
    p = np.asarray(points, dtype=np.float64).astype(precision).astype(np.float64)
    terms = raster_terms(scene, p, np.tile([0.0, 0.0, 1.0], (len(p), 1)), np.zeros(len(p), np.int64), precision)
    assert_in_model(scene, p, terms, MODELS["raster", precision])
    return terms


def assert_in_model(scene, p, terms, precision, normal=None, expected=None, index=None):
    """``terms`` (and a closed form ``expected`` at ``index``, e.g. ``(slice(None), 1)``) lie in the error
    model's interval at the points ``p`` (N, 3) with normals ``normal`` (default +z)."""
    normal = np.tile([0.0, 0.0, 1.0], (len(p), 1)) if normal is None else normal
    bounds = E.term_bounds(scene, np.asarray(p, dtype=np.float64), normal, np.zeros(len(p), np.int64), precision)
    inside = bounds.contains(terms)
    assert inside.all(), (terms[~inside], bounds.low[~inside], bounds.high[~inside])
    if expected is not None:
        low, high = bounds.low[index], bounds.high[index]
        assert np.all((low <= expected) & (expected <= high)), (expected, low, high)


@pytest.fixture(scope="module")
def mitsuba():
    """``mitsuba(scene_toml, points)``: the integrator's terms at the rays' hits; skipped without LLVM."""
    from harness.mitsuba.variant import select_variant

    require_llvm()
    select_variant("llvm_ad_rgb")

    def run(scene_toml: str, points) -> dict:
        scene = loads(scene_toml)
        result = mitsuba_terms(scene, np.asarray(points, dtype=np.float64))
        assert result["hit"].all()
        assert_in_model(scene, result["position"], result["terms"], E.MITSUBA, result["normal"])
        return result

    return run


# ---------------------------------------------------------------------------------------------------------
# Lights at the extremes


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("attenuation", [(1.0, 0.0, 0.0), (0.0, 0.0, 1.0)])
def test_light_at_the_shaded_point_adds_nothing_and_no_nan(precision, attenuation):
    scene = scene_text(PLANE + point((0.25, 0.25, 0.0), 5.0, attenuation), ambient=0.1, ka=1.0)
    at_light = [[0.25, 0.25, 0.0]]
    for terms in (raster(scene, at_light, precision), oracle_terms(loads(scene), np.array(at_light),
                                                                     np.array([[0.0, 0.0, 1.0]]), np.zeros(1, int))):
        assert_in_model(loads(scene), at_light, terms, MODELS["raster", precision],
                        expected=0.1, index=(0, 0))  # ka·Ia
        np.testing.assert_array_equal(terms[0, 1:], 0.0)


def test_point_light_at_the_hit_point_sends_nothing_in_mitsuba(mitsuba):
    """The emitter itself: zero radiance, not inf or NaN, where the distance to it is exactly 0."""
    import drjit as dr
    import mitsuba as mi

    from harness.plugins.loading import load_dict

    light = load_dict({"type": "point_light", "position": [0.25, 0.25, 0.0], "attenuation": [0.0, 0.0, 1.0]})
    it = dr.zeros(mi.Interaction3f, 2)
    it.p = mi.Point3f([0.25, 0.5], [0.25, 0.25], [0.0, 0.0])
    _, spec = light.sample_direction(it, mi.Point2f(0.5))
    spec = np.asarray(spec)
    np.testing.assert_array_equal(spec[:, 0], 0.0)
    # 1/d² at d = 0.25 (exact in float32): the attenuation's own roundings, as the error model counts them.
    np.testing.assert_allclose(spec[:, 1], 16.0, rtol=E.ATTENUATION_ULPS * E.UNIT_ROUNDOFF["float32"])


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("height", [1e30, 1e-20])
def test_lights_very_far_or_very_near_keep_their_direction(precision, height, mitsuba):
    """d² overflows (1e60) or underflows (1e-40) float32: a light straight above still lights with cosθ = 1."""
    scene = scene_text(PLANE + point((0.0, 0.0, height)), ambient=0.0, kd=0.5, ks=0.0)
    terms = raster(scene, [[0.0, 0.0, 0.0]], precision)
    assert_in_model(loads(scene), [[0.0, 0.0, 0.0]], terms, MODELS["raster", precision], expected=0.5,
                    index=(0, 1))
    assert terms[0, 1, 0] > 0.49  # the model's interval is narrow here: the light keeps its direction
    if precision == "float32" and height > 1:  # Mitsuba's hit is float32-close, i.e. exact against 1e30
        assert mitsuba(scene, [[0.0, 0.0, 0.0]])["terms"][0, 1, 0] > 0.49


@pytest.mark.parametrize("precision", PRECISIONS)
def test_zero_coefficients_give_exact_zeros_where_the_light_overflows(precision, mitsuba):
    """kd = ks = 0 under Ip·att = 3.4e38 × 1e10: inf × 0 would be NaN; the model says 0."""
    scene = scene_text(PLANE + point((0.5, 0.0, 1.0), 0.99 * F32_MAX, (1e-10, 0.0, 0.0)), ambient=0.0, kd=0.0,
                       ks=0.0)
    points = [[0.0, 0.0, 0.0], [0.5, 0.0, 0.0], [1.0, 1.0, 0.0]]
    np.testing.assert_array_equal(raster(scene, points, precision), 0.0)
    if precision == "float32":
        np.testing.assert_array_equal(mitsuba(scene, points)["terms"], 0.0)


def test_an_overflowing_float32_term_is_inf_not_nan():
    """A diffuse term of 4 × 3.4e38 × cosθ: inf where it exceeds float32 (correctly rounded), else finite."""
    scene = scene_text(PLANE + point((0.0, 0.0, 1.0), 0.99 * F32_MAX), ambient=0.0, kd=4.0, ks=0.0)
    x = np.array([0.0, 0.5, 3.0, 10.0])  # cosθ = 1/√(1 + x²): 1, 0.89, 0.32, 0.1
    points = np.stack([x, np.zeros(4), np.zeros(4)], axis=1)
    scene_model = loads(scene)
    p = points.astype(np.float32).astype(np.float64)
    diffuse = raster_terms(scene_model, p, np.tile([0.0, 0.0, 1.0], (4, 1)), np.zeros(4, np.int64),
                           "float32")[:, 1, 0]
    expected = 4 * 0.99 * F32_MAX / np.sqrt(1 + x * x)
    assert not np.isnan(diffuse).any()
    np.testing.assert_array_equal(np.isinf(diffuse), expected > F32_MAX)
    finite = expected <= F32_MAX
    bounds = E.term_bounds(scene_model, p, np.tile([0.0, 0.0, 1.0], (4, 1)), np.zeros(4, np.int64))
    low, high = bounds.low[finite, 1, 0], bounds.high[finite, 1, 0]
    assert np.all((low <= diffuse[finite]) & (diffuse[finite] <= high))
    assert np.all((low <= expected[finite]) & (expected[finite] <= high))


@pytest.mark.parametrize("precision", PRECISIONS)
def test_grazing_light_fades_continuously_to_zero_from_above_and_is_zero_below(precision):
    """N·L = c for c from 1e-3 down through 0: diffuse kd·c, no jump; nothing for c <= 0."""
    for c in (1e-3, 1e-4, 1e-5, 0.0, -1e-5, -1e-3):
        scene = scene_text(PLANE + directional((-math.sqrt(1 - c * c), 0.0, -c)), ambient=0.0, kd=0.5, ks=0.5)
        terms = raster(scene, [[0.0, 0.0, 0.0]], precision)
        assert_in_model(loads(scene), [[0.0, 0.0, 0.0]], terms, MODELS["raster", precision],
                        expected=0.5 * max(c, 0.0), index=(0, 1))
        if c <= 0:
            np.testing.assert_array_equal(terms[0, 2], 0.0)


@pytest.mark.parametrize("precision", PRECISIONS)
@pytest.mark.parametrize("n", [0.0, 0.5, 1.0, 1e6])
def test_specular_is_exactly_zero_where_cos_alpha_is_negative(precision, n):
    """No pow of a negative base (NaN for n = 0.5) and no 0⁰ = 1 beyond the lobe: cosα < 0 gives 0."""
    a = math.sqrt(0.5)
    # L at 45° in the xz-plane, R = (−a, 0, a); the eye along +x, far away: V ≈ (1, 0, 0), R·V ≈ −a.
    scene = scene_text(PLANE + directional((-a, 0.0, -a)), origin=(1e3, 0.0, 1.0), target=(0.0, 0.0, 0.0),
                       ambient=0.0, kd=0.0, ks=1.0, n=n)
    np.testing.assert_array_equal(raster(scene, [[0.0, 0.0, 0.0]], precision), 0.0)


# ---------------------------------------------------------------------------------------------------------
# Spot cones


@pytest.mark.parametrize("precision", PRECISIONS)
def test_spot_at_90_degrees_lights_points_exactly_perpendicular_to_its_axis(precision, mitsuba):
    """ψ = 90° = cutoff is inside (ψ <= cutoff): with e = 0 the factor is 0⁰ = 1; cosψ >= cos(90°) = 6e-17 is not."""
    scene = scene_text(PLANE + spot((0.0, 0.0, 1.0), (1.0, 0.0, 0.0), 90.0), ambient=0.0, kd=0.5, ks=0.0)
    on_edge = [[0.0, 0.0, 0.0]]  # L = (0, 0, 1) ⟂ axis (1, 0, 0) exactly
    # Exactly on the edge: any precision may land on either side (the model's threshold), but with these
    # exactly representable vectors every backend computes 1 − cosψ = 1 exactly and must keep ψ = cutoff inside.
    np.testing.assert_array_equal(raster(scene, on_edge, precision)[0, 1], 0.5)
    expected = oracle_terms(loads(scene), np.array(on_edge), np.array([[0.0, 0.0, 1.0]]), np.zeros(1, int))
    np.testing.assert_array_equal(expected[0, 1], 0.5)
    if precision == "float32":
        np.testing.assert_array_equal(mitsuba(scene, on_edge)["terms"][0, 1], 0.5)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_spot_cutoff_0_lights_its_axis_only(precision):
    scene = scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 0.0), ambient=0.0, kd=0.5, ks=0.0)
    diffuse = raster(scene, [[0.0, 0.0, 0.0], [1e-6, 0.0, 0.0], [0.5, 0.0, 0.0]], precision)[:, 1, 0]
    np.testing.assert_array_equal(diffuse, [0.5, 0.0, 0.0])  # exact vectors: 1 − cosψ = 0 on the axis


@pytest.mark.parametrize("precision", PRECISIONS)
def test_narrow_spot_keeps_its_cone_in_float32(precision, mitsuba):
    """cutoff 0.05°: float32 cos(cutoff) would be 1 − 3.6e-7 instead of 1 − 3.8e-7, a cone 3 % too narrow."""
    scene = scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 0.05), ambient=0.0, kd=0.5, ks=0.0)
    radius = math.tan(math.radians(0.05))
    points = [[0.99 * radius, 0.0, 0.0], [1.01 * radius, 0.0, 0.0]]
    lit = raster(scene, points, precision)[:, 1, 0] > 0
    np.testing.assert_array_equal(lit, [True, False])
    if precision == "float32":
        np.testing.assert_array_equal(mitsuba(scene, points)["terms"][:, 1, 0] > 0, [True, False])


@pytest.mark.parametrize("precision", PRECISIONS)
def test_huge_spot_falloff_matches_its_closed_form(precision):
    """e = 1e6: cosψ^e at ψ = 1e-3 is e^(−½); from 1 − cosψ, not log(cosψ) (2 % off in float32)."""
    scene = scene_text(PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, -1.0), 30.0, exponent=1e6), ambient=0.0, kd=0.5,
                       ks=0.0)
    psi = 1e-3
    point_ = [[math.tan(psi), 0.0, 0.0]]
    rounded = np.asarray(point_).astype(precision).astype(np.float64)
    psi = math.atan(rounded[0, 0])  # the point the kernel sees
    # falloff × cosθ (θ = ψ here), with 1 − cosψ = 2 sin²(ψ/2): float64 cos(ψ)^1e6 would be 1e-10 off itself.
    expected = 0.5 * math.exp(1e6 * math.log1p(-2 * math.sin(psi / 2) ** 2)) * math.cos(psi)
    terms = raster(scene, point_, precision)
    assert_in_model(loads(scene), rounded, terms, MODELS["raster", precision], expected=expected, index=(0, 1))
    assert abs(terms[0, 1, 0] / expected - 1) < (3e-4 if precision == "float32" else 1e-9)


# ---------------------------------------------------------------------------------------------------------
# Geometry


def test_vertex_normals_do_not_depend_on_where_the_mesh_is():
    """A sphere at 1e6 gets the normals it has at the origin (a planar quad's halves count once there too)."""
    here = m.Sphere(name="s", material="m", smooth=True, index=0, tessellation=32).triangulate()
    far = m.Sphere(name="s", material="m", smooth=True, index=0, tessellation=32, center=(1e6,) * 3).triangulate()
    np.testing.assert_allclose(far.n_world, here.n_world, atol=1e-8)


@pytest.mark.parametrize("precision", PRECISIONS)
def test_zero_length_vertex_normals_shade_ambient_only_and_finite(precision):
    """Where the interpolated normal vanishes there is no N: ambient only (the rasterizer's documented rule)."""
    from harness.raster import render
    from harness.scene import TriangleMesh

    scene = loads(scene_text(PLANE + point((0.0, 0.0, 2.0)), width=24, height=18))
    p = np.array([[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [0.0, 1.0, 0.0]])
    mesh = TriangleMesh(p, np.array([[0, 1, 2]]), np.zeros((3, 3)))
    result = render(scene, meshes=[mesh], dtype=precision)
    covered = result.aovs["coverage"] > 0
    assert covered.sum() > 20 and np.isfinite(result.rgb).all()
    np.testing.assert_array_equal(result.aovs["diffuse"][covered], 0.0)
    np.testing.assert_allclose(result.rgb[covered], 0.1, rtol=1e-7)
