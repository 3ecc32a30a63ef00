"""cosⁿα in float32: the naive pow fails as the issue measured, the stable form stays within its bound.

Then the same claim for the code that ships: the rasterizer's kernel and the ``phong`` BSDF at random unit
vectors and exponents (hypothesis), against the float64 oracle on the same float32 inputs.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from environment_support import examples, require_llvm
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from harness.raster import inputs as kernel_inputs
from harness.raster import shaders
from harness.scene import model as m
from harness.shading import error_model as E
from harness.shading import specular_power
from harness.stability import judge as J
from harness.stability.cosn import (
    ANGLES,
    EPS32,
    EXPONENTS,
    cos_power_row,
    issue_example,
    naive_float32,
    stable_float32,
)


def test_naive_pow_reproduces_the_issue_and_the_stable_form_fixes_it():
    """cos(1e-3)^1e6: naive float32 0.621 against the exact 0.6065 (2.3 %), the stable form to 1e-6."""
    example = issue_example(1e-3, 1e6)
    assert example["exact"] == pytest.approx(math.exp(-0.5), rel=1e-6)  # cos(α)^n ≈ e^(−nα²/2)
    assert example["naive_float32"] == pytest.approx(0.621, abs=5e-4)
    assert example["stable_float32"] == pytest.approx(example["exact"], rel=1e-6)


@pytest.mark.parametrize("n", [1e4, 1e6])
def test_naive_pow_error_grows_like_n_times_the_rounding_of_cos(n):
    """R·V rounds to within half a float32 ulp below 1 (2⁻²⁵) at best, so the error is at least ~n·2⁻²⁶."""
    row = cos_power_row(n, 1e-4, count=256)
    assert row.naive_error > n * EPS32 / 4
    assert row.stable_error < 100 * EPS32


@pytest.mark.parametrize("n", EXPONENTS)
@pytest.mark.parametrize("alpha", ANGLES)
def test_stable_float32_is_within_its_bound_for_every_exponent_and_angle(n, alpha):
    row = cos_power_row(n, alpha, count=256)
    assert row.stable_error is None or row.stable_error <= row.stable_bound
    assert row.stable_max_value <= 1.0


@pytest.mark.parametrize("n", [1e2, 1e6, 1e8])
def test_stable_form_never_exceeds_one_where_R_equals_V_but_naive_pow_does(n):
    """cosα = R·V of a float32 unit vector with itself rounds above 1; pow amplifies it to (1 + 2⁻²³)ⁿ."""
    row = cos_power_row(n, 0.0, count=256)
    assert row.stable_max_value == 1.0
    assert row.naive_max_value > 1.0 + n * EPS32 / 2


def test_stable_form_is_continuous_in_alpha_where_naive_pow_is_a_staircase():
    """n = 1e6 near α = 0: float32 cosα moves in steps of 6e-8, each a jump of ~6 % in cosⁿα."""
    n = 1e6
    alpha = np.linspace(1e-5, 3e-3, 2000)
    r = np.stack([np.sin(alpha), np.zeros_like(alpha), np.cos(alpha)], axis=1).astype(np.float32)
    v = np.tile(np.array([0.0, 0.0, 1.0], np.float32), (len(alpha), 1))
    stable, naive = stable_float32(r, v, n).astype(float), naive_float32(r, v, n).astype(float)
    exact = np.cos(alpha) ** n
    # The exact curve's steepest step on this grid is about 1.3e-3; a jump is anything well above it.
    steepest = np.abs(np.diff(exact)).max()
    assert np.abs(np.diff(stable)).max() < 1.01 * steepest + 1e-6
    assert np.abs(np.diff(naive)).max() > 20 * steepest
    assert np.all(np.diff(stable) <= 1e-6)  # non-increasing up to float32 rounding of the values


# ---------------------------------------------------------------------------------------------------------
# The shipped code at random unit vectors and exponents

unit_vectors = st.tuples(*[st.floats(-1.0, 1.0, allow_nan=False)] * 3).filter(
    lambda v: 0.1 < math.sqrt(sum(c * c for c in v))).map(lambda v: np.asarray(v) / np.linalg.norm(v))
exponents = st.one_of(st.sampled_from([0.0, 1.0]), st.floats(0.0, 1e12, allow_nan=False))


def _specular_scene(to_light: np.ndarray, view: np.ndarray, n: float, model: str = "phong") -> m.Scene:
    """A point at the origin lit by a directional light from ``to_light``, seen from ``view`` (ks = 1)."""
    camera = m.Camera(origin=tuple(view), target=(0.0, 0.0, 0.0), up=(0.3, 0.2, 1.0) if abs(view[2]) < 0.9
                      else (1.0, 0.0, 0.0), fov=40.0, width=4, height=4)
    material = m.Material("m", ka=(0.0,) * 3, kd=(0.0,) * 3, ks=(1.0,) * 3, n=n, model=model)
    light = m.DirectionalLight(intensity=(1.0,) * 3, shadows=False, direction=tuple(-to_light))
    sphere = m.Sphere(name="s", material="m", smooth=True, index=0)
    return m.Scene("cosn", "cosn", camera, (0.0,) * 3, {"m": material}, (sphere,), (light,))


def _unit(*v: float) -> np.ndarray:
    return np.asarray(v) / np.linalg.norm(v)


@pytest.mark.property
@settings(max_examples=examples(300), suppress_health_check=[HealthCheck.too_slow])
@given(normal=unit_vectors, to_light=unit_vectors, view=unit_vectors, n=exponents)
# Found on a fresh clone (issue "Verdicts you can trust"): n < 1 with cosα = 2e-5, where d(cosⁿα)/d(cosα) =
# n·cosⁿ⁻¹α ≈ 836 turns float32's rounding of the vectors into 2.3e-5 of the peak.
@example(normal=_unit(-1e-5, 0.0, 1.0), to_light=_unit(0.0, 0.0, 1.0), view=_unit(-1.0, 0.0, 0.0), n=0.25)
def test_raster_kernel_terms_lie_in_the_error_models_interval_for_random_vectors_and_exponents(
        normal, to_light, view, n):
    """Finite, in [0, 1] and in the interval of the error model, in float32 and float64."""
    _check_kernel_in_interval(normal, to_light, view, n, "phong")


@pytest.mark.property
@settings(max_examples=examples(300), suppress_health_check=[HealthCheck.too_slow])
@given(normal=unit_vectors, to_light=unit_vectors, view=unit_vectors, n=exponents)
@example(normal=_unit(0.0, 0.0, 1.0), to_light=_unit(0.3, 0.0, 1.0), view=-_unit(0.3, 0.0, 1.0), n=10.0)
@example(normal=_unit(0.0, 0.0, 1.0), to_light=_unit(0.3, 0.0, 1.0), view=-_unit(0.3, 1e-7, 1.0), n=0.0)
def test_raster_kernel_blinn_phong_terms_lie_in_the_error_models_interval_for_random_vectors_and_exponents(
        normal, to_light, view, n):
    """As for Phong, with the half vector; the examples put L (almost) opposite V, where H is undefined."""
    _check_kernel_in_interval(normal, to_light, view, n, "blinn-phong")


def _check_kernel_in_interval(normal, to_light, view, n, specular_model):
    for precision, model in (("float32", E.RASTER_FLOAT32), ("float64", E.RASTER_FLOAT64)):
        # The kernel sees these inputs in its precision: the oracle gets the same rounded vectors.
        nrm, light, eye = (x.astype(precision).astype(np.float64) for x in (normal, to_light, view))
        scene = _specular_scene(light, eye, n, specular_model)
        p, nn, obj = np.zeros((1, 3)), nrm[None], np.zeros(1, np.int64)
        inputs = kernel_inputs.shading_inputs(scene, np.dtype(precision), None)
        value = shaders.shade_points(p, nn, nn, obj, inputs).astype(np.float64).reshape(1, 3, 3)
        bounds = E.term_bounds(scene, p, nn, obj, model)
        verdict = J.judge(value, bounds, J.upper_bound(scene, p, obj), output=precision)
        assert verdict.passed, (precision, value[0, 2, 0], bounds.low[0, 2, 0], bounds.high[0, 2, 0])
        assert 0.0 <= value[0, 2, 0] <= 1.0


@pytest.fixture(scope="module")
def phong_bsdf():
    """The ``phong`` BSDF class loader in ``llvm_ad_rgb``; needs a usable libLLVM."""
    require_llvm()
    import mitsuba as mi

    from harness import plugins

    mi.set_variant("llvm_ad_rgb")
    plugins.register()
    return mi


@pytest.mark.property
@settings(max_examples=examples(100))
@given(n=exponents, seed=st.integers(0, 2**32 - 1))
def test_phong_bsdf_specular_equals_the_oracle_for_random_directions_and_exponents(phong_bsdf, n, seed):
    """256 random (wi, wo) per example, a quarter within 1/√n of the mirror direction, where cosⁿα matters."""
    mi = phong_bsdf
    import drjit as dr

    rng = np.random.default_rng(seed)
    wi = rng.normal(size=(256, 3))
    wi /= np.linalg.norm(wi, axis=1, keepdims=True)
    wo = rng.normal(size=(256, 3))
    near_mirror = wi[:64] * [-1.0, -1.0, 1.0] + rng.normal(scale=1.0 / math.sqrt(max(n, 1.0)), size=(64, 3))
    wo[:64] = near_mirror
    wo /= np.linalg.norm(wo, axis=1, keepdims=True)
    wi, wo = wi.astype(np.float32).astype(np.float64), wo.astype(np.float32).astype(np.float64)
    bsdf = mi.load_dict({"type": "phong", "kd": 0.0, "ks": 1.0, "n": float(n)})
    ctx = mi.BSDFContext()
    ctx.component = 1
    si = dr.zeros(mi.SurfaceInteraction3f, len(wi))
    si.wi = mi.Vector3f(*wi.T)
    value = np.asarray(bsdf.eval(ctx, si, mi.Vector3f(*wo.T)), dtype=np.float64)[0]
    mirror = wo * [-1.0, -1.0, 1.0]
    expected = np.where(wo[:, 2] > 0, specular_power(mirror, wi, n), 0.0)
    assert np.isfinite(value).all() and (value >= 0).all() and (value <= 1.0).all()
    low, high, _ = E.local_specular_bounds(wi, wo, n)
    assert np.all((low <= expected) & (expected <= high))
    outside = np.flatnonzero((value < low) | (value > high))
    assert not len(outside), (n, value[outside[:3]], low[outside[:3]], high[outside[:3]])
