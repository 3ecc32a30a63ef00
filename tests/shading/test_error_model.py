"""The error model: its intervals follow the conditioning of each term, and they are narrow enough to catch
real mistakes (a textbook float32 pow, a skipped reflection, a misplaced light) while holding every backend
(the stability sweep and the backend tests check that side)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.scene import model as m
from harness.shading import error_model as E
from harness.shading import shade

UP = np.array([0.0, 0.0, 1.0])


def scene_of(light: m.Light, eye=(0.0, 0.0, 1.0), n: float = 10.0, ks: float = 1.0, kd: float = 0.0) -> m.Scene:
    up = (0.0, 1.0, 0.0) if abs(eye[1]) < 0.9 * np.linalg.norm(eye) else (1.0, 0.0, 0.0)
    camera = m.Camera(origin=tuple(eye), target=(0.0, 0.0, 0.0), up=up, fov=40.0, width=4, height=4)
    material = m.Material("m", ka=(0.1,) * 3, kd=(kd,) * 3, ks=(ks,) * 3, n=n)
    plane = m.Rectangle(name="plane", material="m", smooth=True, index=0, normal=(0.0, 0.0, 1.0), size=(10.0, 10.0))
    return m.Scene("probe", "probe", camera, (1.0,) * 3, {"m": material}, (plane,), (light,))


def sun(direction, intensity: float = 1.0) -> m.DirectionalLight:
    return m.DirectionalLight(intensity=(intensity,) * 3, shadows=False, direction=tuple(direction))


def bounds_at(scene: m.Scene, points, precision=E.RASTER_FLOAT32) -> E.TermBounds:
    points = np.asarray(points, dtype=np.float64)
    return E.term_bounds(scene, points, np.tile(UP, (len(points), 1)), np.zeros(len(points), np.int64), precision)


def highlight_points(n: float, count: int = 101) -> np.ndarray:
    """Points of z = 0 across the highlight of a head-on light seen from (0, 0, 1): α ≈ x out to ~4/√n."""
    x = np.linspace(0.0, 4.0 / math.sqrt(n), count)
    return np.stack([x, np.zeros_like(x), np.zeros_like(x)], axis=1)


def test_every_interval_contains_the_oracles_value_and_float64_ones_are_narrower():
    scene = scene_of(sun((0.3, -0.2, -1.0)), eye=(0.5, 0.2, 2.0), n=40.0, kd=0.5)
    points = np.random.default_rng(1).uniform(-1, 1, size=(200, 3)) * [1, 1, 0]
    f32, f64 = bounds_at(scene, points), bounds_at(scene, points, E.RASTER_FLOAT64)
    for b in (f32, f64):
        assert np.all((b.low <= b.value) & (b.value <= b.high))
    assert np.all(f64.width <= f32.width)
    assert np.all(f64.low >= f32.low) and np.all(f64.high <= f32.high)


def test_a_well_conditioned_interval_scales_with_the_unit_roundoff():
    """Away from thresholds the width is first order in u: the widths' ratio lies between that of the arithmetic's
    unit roundoffs, (u32 + u64) / (2·u64) ≈ 2^28 (the oracle's own float64 rounding counts for both), and that
    of the final rounding to the output type, u32 / u64 = 2^29."""
    scene = scene_of(sun((0.3, 0.0, -1.0)), eye=(0.0, 0.0, 2.0), n=20.0, kd=0.5)
    points = [[0.2, 0.1, 0.0], [-0.3, 0.4, 0.0]]
    ratio = bounds_at(scene, points).width / bounds_at(scene, points, E.RASTER_FLOAT64).width
    assert np.all((ratio[:, 1:] >= E.RASTER_FLOAT32.u / E.RASTER_FLOAT64.u) & (ratio[:, 1:] <= 2.0**29))


def test_the_textbook_float32_pow_falls_outside_the_float32_interval_at_n_1e6():
    """cos(α)ⁿ as pow(R·V, n) in float32 is off by n·u relative (2–15 % at n = 1e6): the model, which allows
    what the stable form costs, must reject it — its intervals are narrower than that mistake."""
    n = 1e6
    scene = scene_of(sun((0.0, 0.0, -1.0)), n=n)
    points = highlight_points(n)
    eye = np.asarray(scene.camera.origin, dtype=np.float32)
    view = eye - points.astype(np.float32)
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    naive = np.power(view[:, 2], np.float32(n)).astype(np.float64)  # R = N = (0, 0, 1): R·V = V_z
    bounds = bounds_at(scene, points)
    outside = (naive < bounds.low[:, 2, 0]) | (naive > bounds.high[:, 2, 0])
    assert outside.mean() > 0.5


def test_a_model_that_skips_the_reflection_falls_outside_the_interval():
    """cosα taken as L·V instead of R·V (R = 2(N·L)N − L): caught wherever the two differ by more than rounding."""
    light = sun(-np.array([math.sin(math.radians(30)), 0.0, math.cos(math.radians(30))]))
    scene = scene_of(light, eye=(-1.0, 0.0, 1.5), n=20.0)
    points = np.stack([np.linspace(-0.5, 0.5, 41), np.zeros(41), np.zeros(41)], axis=1)
    bounds = bounds_at(scene, points)
    to_light = -np.asarray(light.direction) / np.linalg.norm(light.direction)
    view = np.asarray(scene.camera.origin) - points
    view /= np.linalg.norm(view, axis=1, keepdims=True)
    wrong = np.clip(view @ to_light, 0.0, None) ** 20.0
    assert ((wrong < bounds.low[:, 2, 0]) | (wrong > bounds.high[:, 2, 0])).all()


def test_a_light_misplaced_by_a_thousandth_falls_outside_the_interval():
    light = m.PointLight(intensity=(1.0,) * 3, shadows=False, position=(0.3, 0.2, 1.0), attenuation=(1.0, 0.0, 0.0))
    moved = m.PointLight(intensity=(1.0,) * 3, shadows=False, position=(0.301, 0.2, 1.0), attenuation=(1.0, 0.0, 0.0))
    scene = scene_of(light, eye=(0.0, 0.0, 2.0), n=30.0, kd=0.5)
    points = np.random.default_rng(2).uniform(-1, 1, size=(100, 3)) * [1, 1, 0]
    bounds = bounds_at(scene, points)
    misplaced = shade(points, np.tile(UP, (100, 1)), np.asarray(scene.camera.origin), scene.materials["m"], (moved,),
                      np.ones(3))
    wrong = np.stack([misplaced.ambient, misplaced.diffuse, misplaced.specular], axis=1)
    caught = ((wrong < bounds.low) | (wrong > bounds.high)).any(axis=(1, 2))
    assert caught.mean() > 0.9


def test_n_below_one_widens_the_interval_as_cos_alpha_to_the_n_minus_one_near_cos_alpha_zero():
    """d(cosⁿα) = n·cosⁿ⁻¹α·d(cosα): with n = 0.25, going from cosα = 2e-3 to 2e-5 widens it 100^0.75 ≈ 32×."""
    n = 0.25

    def width_at(cos_alpha: float) -> float:
        # Light head-on (R = N), the viewer at angle α from the normal, far away: V is constant.
        alpha = math.acos(cos_alpha)
        eye = np.array([math.sin(alpha), 0.0, cos_alpha]) * 10.0
        return float(bounds_at(scene_of(sun((0.0, 0.0, -1.0)), eye=eye, n=n), [[0.0, 0.0, 0.0]]).width[0, 2, 0])

    ratio = width_at(2e-5) / width_at(2e-3)
    assert 100**0.75 / 1.5 < ratio < 100**0.75 * 1.5


def test_the_issues_example_lies_in_the_float32_interval_its_old_tolerance_missed():
    """normal (−1e-5, 0, 1), light (0, 0, 1), viewer (−1, 0, 0), n = 0.25: float32 0.0668967, oracle 0.0668740."""
    normal = np.array([-1e-5, 0.0, 1.0]) / np.linalg.norm([-1e-5, 0.0, 1.0])
    scene = scene_of(sun((0.0, 0.0, -1.0)), eye=(-1.0, 0.0, 0.0), n=0.25)
    bounds = E.term_bounds(scene, np.zeros((1, 3)), normal[None], np.zeros(1, np.int64), E.RASTER_FLOAT32)
    assert bounds.value[0, 2, 0] == pytest.approx(0.0668740, abs=1e-7)
    assert bounds.low[0, 2, 0] <= 0.0668967 <= bounds.high[0, 2, 0]
    assert 0.0668967 - bounds.value[0, 2, 0] > 64 * 2.0**-24 * 1.5  # beyond the old tolerance 64·u·(1 + √n)


def test_points_within_rounding_of_a_decision_are_marked_as_thresholds():
    grazing = sun((-1.0, 0.0, -1e-9))  # N·L = 1e-9: inside the rounding of cosθ
    clear = sun((-1.0, 0.0, -1.0))
    assert bounds_at(scene_of(grazing, n=5.0), [[0.1, 0.0, 0.0]]).threshold.all()
    assert not bounds_at(scene_of(clear, n=5.0), [[0.1, 0.0, 0.0]]).threshold.any()
    edge = m.SpotLight(intensity=(1.0,) * 3, shadows=False, position=(0.0, 0.0, 1.0), attenuation=(1.0, 0.0, 0.0),
                       direction=(0.0, 0.0, -1.0), cutoff=45.0, exponent=0.0)
    b = bounds_at(scene_of(edge, kd=0.5), [[1.0, 0.0, 0.0], [0.5, 0.0, 0.0]])  # on the cone's edge, inside
    assert b.threshold.tolist() == [True, False]
    assert b.low[0, 1, 0] == 0.0 and b.high[0, 1, 0] > 0.0  # either answer is right on the edge


def test_exponent_zero_is_a_step_at_cos_alpha_zero_and_one_before_it():
    low, high = E.power_interval(np.array([0.5, 1.0 - 1e-9, 1.5]), np.array([0.5, 1.0 + 1e-9, 1.5]), 0.0, 1e-8)
    assert low.tolist() == [1.0, 0.0, 0.0] and high.tolist() == [1.0, 1.0, 0.0]


def test_claimed_accuracy_grows_with_n_and_sets_where_each_precision_stops_being_accurate():
    widths = [E.claimed_accuracy("float32", n) for n in (1.0, 1e3, 1e6, 1e9)]
    assert widths == sorted(widths) and widths[-1] > E.ACCURATE_FRACTION > widths[0]
    assert 1e6 <= E.accurate_up_to("float32") < 1e7  # where √n·u·(a hundred roundings) reaches 1/128
    assert E.accurate_up_to("float64") > 1e20


def test_precision_names_are_checked():
    with pytest.raises(ValueError, match="arithmetic: must be one of"):
        E.Precision("float16")
