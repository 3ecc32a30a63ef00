"""``point_light``, ``spot_light`` and ``directional_light``: closed forms and Mitsuba's own emitters."""

from __future__ import annotations

import drjit as dr
import mitsuba as mi
import numpy as np
import pytest

from harness.scene import model as m
from harness.shading import error_model as E

#: A value computed from float32 inputs by a dozen float32 operations or fewer, each rounding once: the closed
#: forms of emitter quantities that the error model does not cover (directions, distances, weights).
RTOL = 16 * E.UNIT_ROUNDOFF["float32"]
#: Our emitters against Mitsuba's built-in ones: the same float32 operations, perhaps in another order (a few u
#: relative; and absolute, of the O(1) terms, where they nearly cancel).
SAME_OPERATIONS = dict(rtol=8 * E.UNIT_ROUNDOFF["float32"], atol=2 * E.UNIT_ROUNDOFF["float32"])
FIELDS = ("p", "d", "dist", "pdf", "delta")


def rows(value, count: int) -> np.ndarray:
    """A Dr.Jit value as ``count`` float64 rows: JIT vectors ``(3, N)`` -> ``(N, 3)``, width 1 broadcast."""
    array = np.asarray(value, dtype=np.float64)
    if dr.is_jit_v(mi.Float) and array.ndim == 2:
        array = array.T
    return np.broadcast_to(array, (count,) + array.shape[1:]) if array.shape[:1] != (count,) else array


def sample_direction(emitter, points: np.ndarray) -> dict[str, np.ndarray]:
    """``emitter.sample_direction`` at reference points ``(N, 3)``: record fields and ``spec``."""
    count = len(points)
    if dr.is_jit_v(mi.Float):
        it = dr.zeros(mi.Interaction3f, count)
        it.p = mi.Point3f(*points.T)
        ds, spec = emitter.sample_direction(it, mi.Point2f(0.5))
        result = {name: rows(getattr(ds, name), count) for name in FIELDS}
        return dict(result, spec=rows(spec, count), eval=rows(emitter.eval_direction(it, ds), count),
                    pdf_direction=rows(emitter.pdf_direction(it, ds), count))
    records = []
    for point in points:
        it = mi.Interaction3f()
        it.p = mi.Point3f(*point)
        ds, spec = emitter.sample_direction(it, mi.Point2f(0.5))
        records.append({**{name: getattr(ds, name) for name in FIELDS}, "spec": spec,
                        "eval": emitter.eval_direction(it, ds), "pdf_direction": emitter.pdf_direction(it, ds)})
    return {name: np.array([np.asarray(r[name], dtype=np.float64) for r in records]) for name in records[0]}


def reference_points(count: int, seed: int = 0) -> np.ndarray:
    points = np.random.default_rng(seed).uniform(-3, 3, size=(count if dr.is_jit_v(mi.Float) else 20, 3))
    return points.astype(np.float32).astype(np.float64)


def assert_emits_in_model(light: m.Light, points: np.ndarray, record: dict, closed_form=None) -> E.Arriving:
    """The emitter's ``spec`` (and a test's own ``closed_form``) in the error model's interval of Ip·att·cone at
    ``points``; its direction and distance within the model's errors of the oracle's."""
    model = E.arriving(light, points, E.MITSUBA)
    low, high = model.intensity_bounds(light)
    assert np.all((low <= record["spec"]) & (record["spec"] <= high)), "emitted value outside the error model"
    if closed_form is not None:
        assert np.all((low <= closed_form) & (closed_form <= high)), "closed form outside the error model"
    assert np.all(np.linalg.norm(record["d"] - model.to_light, axis=-1) <= model.light_error)
    if not isinstance(light, m.DirectionalLight):
        assert np.all(np.abs(record["dist"] - model.dist) <= model.dist_error)
    return model


def attenuated(position, intensity, attenuation, points):
    """float64: unit directions to the light, distances, ``Ip / (c0 + c1 d + c2 d^2)``."""
    offset = np.asarray(position) - points
    distance = np.linalg.norm(offset, axis=-1)
    c0, c1, c2 = attenuation
    return offset / distance[:, None], distance, np.multiply.outer(1 / (c0 + c1 * distance + c2 * distance**2),
                                                                   intensity)


def test_point_light_sample_direction_is_intensity_times_attenuation(variant):
    position, intensity, attenuation = (0.5, -1.0, 2.0), (3.0, 2.0, 1.0), (0.5, 0.25, 0.125)
    light = mi.load_dict({"type": "point_light", "position": list(position), "intensity": list(intensity),
                          "attenuation": list(attenuation)})
    points = reference_points(1000)
    record = sample_direction(light, points)
    _, _, expected = attenuated(position, intensity, attenuation, points)
    model = m.PointLight(intensity=intensity, shadows=False, position=position, attenuation=attenuation)
    assert_emits_in_model(model, points, record, closed_form=expected)
    np.testing.assert_allclose(record["p"], np.broadcast_to(position, points.shape), rtol=0)
    np.testing.assert_array_equal(record["pdf"], 1.0)
    np.testing.assert_array_equal(record["delta"], 1.0)
    np.testing.assert_allclose(record["eval"], record["spec"], **SAME_OPERATIONS)  # as Mitsuba's point.cpp
    np.testing.assert_array_equal(record["pdf_direction"], 0.0)
    assert light.flags() == +mi.EmitterFlags.DeltaPosition


def test_point_light_with_inverse_square_attenuation_equals_builtin_point(variant):
    ours = mi.load_dict({"type": "point_light", "position": [0.5, -1.0, 2.0], "intensity": [3.0, 2.0, 1.0],
                         "attenuation": [0, 0, 1]})
    theirs = mi.load_dict({"type": "point", "position": [0.5, -1.0, 2.0],
                           "intensity": {"type": "rgb", "value": [3.0, 2.0, 1.0]}})
    points = reference_points(1000, seed=1)
    a, b = sample_direction(ours, points), sample_direction(theirs, points)
    for name in ("p", "d", "dist", "spec"):
        np.testing.assert_allclose(a[name], b[name], **SAME_OPERATIONS, err_msg=name)


def spot_points(angles_degrees, distance: float, position, axis) -> np.ndarray:
    """Points at ``distance`` from the light whose light-to-point rays make the given angles with ``axis``."""
    axis = np.asarray(axis) / np.linalg.norm(axis)
    side = np.cross(axis, [0.3, 0.5, 0.8])
    side /= np.linalg.norm(side)
    psi = np.radians(angles_degrees)[:, None]
    return np.asarray(position) + distance * (np.cos(psi) * axis + np.sin(psi) * side)


def test_spot_is_zero_outside_cutoff_and_cos_power_inside(variant):
    position, axis, cutoff, exponent = np.array([0.0, 0.0, 3.0]), np.array([0.2, -0.1, -1.0]), 20.0, 3.0
    light = mi.load_dict({"type": "spot_light", "position": list(position), "direction": list(axis * 7),
                          "cutoff": cutoff, "exponent": exponent, "intensity": 2.0})
    angles = np.array([0.0, 1.0, 5.0, 10.0, 19.9, 20.1, 25.0, 60.0, 120.0, 180.0])
    points = spot_points(angles, 2.0, position, axis).astype(np.float32).astype(np.float64)
    record = sample_direction(light, points)
    to_light = (position - points) / np.linalg.norm(position - points, axis=-1, keepdims=True)
    cos_psi = -to_light @ (axis / np.linalg.norm(axis))
    expected = np.where(angles <= cutoff, cos_psi**exponent, 0.0) * 2.0  # attenuation default: none
    spot = m.SpotLight(intensity=(2.0,) * 3, shadows=False, position=tuple(position), attenuation=(1.0, 0.0, 0.0),
                       direction=tuple(axis * 7), cutoff=cutoff, exponent=exponent)
    model = assert_emits_in_model(spot, points, record, closed_form=np.repeat(expected[:, None], 3, axis=1))
    assert not model.threshold.any()  # no probe within rounding of the edge: each answer below is decided
    assert (record["spec"][angles < cutoff] > 0).all() and (record["spec"][angles > cutoff] == 0).all()
    np.testing.assert_allclose(record["eval"], record["spec"], **SAME_OPERATIONS)


@pytest.mark.parametrize(("exponent", "lit_behind"), [(0.0, 1.0), (2.0, 0.0)])
def test_wide_spot_uses_zero_to_the_zero_equals_one_beyond_ninety_degrees(variant, exponent, lit_behind):
    light = mi.load_dict({"type": "spot_light", "direction": [0, 0, 1], "cutoff": 150.0, "exponent": exponent})
    record = sample_direction(light, spot_points(np.array([30.0, 120.0, 160.0]), 1.0, (0, 0, 0), (0, 0, 1)))
    np.testing.assert_allclose(record["spec"][:, 0], [np.cos(np.radians(30.0)) ** exponent, lit_behind, 0.0],
                               rtol=1e-6)
    assert np.isfinite(record["spec"]).all()


@pytest.mark.parametrize(("cutoff", "axis", "point"), [
    (90.0, (1.0, 0.0, 0.0), (0.0, 0.0, -1.0)),  # ψ = 90°: the point lies in the plane through the light ⟂ its axis
    (180.0, (0.0, 0.0, 1.0), (0.0, 0.0, -1.0)),  # ψ = 180°: straight behind the spot
])
def test_a_point_exactly_on_the_cone_edge_is_inside_in_every_variant(variant, cutoff, axis, point):
    """ψ = cutoff is inside (ψ <= cutoff) in the JIT (float32) and the scalar variant, whose Python plugin code runs
    in float64: with 2·sin²(45°) = 1 − 2e-16 as the edge a 90° cone would leave ψ = 90° out there. The plugin, the
    oracle and the rasterizer share one edge, :func:`harness.registry.cone_edge` (exact: 1 at 90°, 2 at 180°)."""
    from harness.registry import cone_edge
    from harness.scene import SpotLight
    from harness.shading import light_at

    assert (cone_edge(90.0), cone_edge(180.0)) == (1.0, 2.0)
    light = mi.load_dict({"type": "spot_light", "direction": list(axis), "cutoff": cutoff, "exponent": 0.0,
                          "intensity": 3.0})
    record = sample_direction(light, np.array([point]))
    np.testing.assert_array_equal(record["spec"], [[3.0] * 3])  # 0⁰ = 1 with exponent 0: the whole intensity
    spot = SpotLight(intensity=(3.0,) * 3, shadows=False, position=(0.0, 0.0, 0.0), attenuation=(1.0, 0.0, 0.0),
                     direction=axis, cutoff=cutoff, exponent=0.0)
    np.testing.assert_array_equal(light_at(spot, np.array([point]))[1], [[3.0] * 3])  # the oracle agrees


def test_spot_with_zero_cutoff_lights_nothing_off_axis(variant):
    light = mi.load_dict({"type": "spot_light", "direction": [0, 0, -1], "cutoff": 0.0})
    record = sample_direction(light, spot_points(np.array([1e-3, 0.1, 5.0]), 1.0, (0, 0, 0), (0, 0, -1)))
    np.testing.assert_array_equal(record["spec"], 0.0)


def test_directional_light_places_its_source_outside_the_bounding_sphere(variant):
    direction, radius, center = np.array([1.0, -2.0, -2.0]), 5.0, np.array([1.0, 0.0, 0.0])
    light = mi.load_dict({"type": "directional_light", "direction": list(direction), "intensity": [1.0, 2.0, 3.0],
                          "scene_center": list(center), "scene_radius": radius})
    points = reference_points(500, seed=2) * 4  # some outside the sphere
    record = sample_direction(light, points)
    unit = direction / 3.0
    expected_dist = 2 * np.maximum(radius, np.linalg.norm(points - center, axis=-1))
    np.testing.assert_allclose(record["d"], np.broadcast_to(-unit, points.shape), rtol=RTOL, atol=1e-7)
    np.testing.assert_allclose(record["dist"], expected_dist, rtol=RTOL)
    np.testing.assert_allclose(record["p"], points - unit * expected_dist[:, None], rtol=RTOL, atol=1e-5)
    assert (np.linalg.norm(record["p"] - center, axis=-1) >= radius).all()
    np.testing.assert_array_equal(record["spec"], np.broadcast_to([1.0, 2.0, 3.0], points.shape))
    np.testing.assert_array_equal(record["pdf"], 1.0)
    assert light.flags() == mi.EmitterFlags.Infinite | mi.EmitterFlags.DeltaDirection
    assert not light.bbox().valid()


def test_light_tracing_rays_start_at_the_light_with_their_weights(jit_variant):
    count = 10000
    rng = mi.PCG32(size=count)
    sample = mi.Point2f(rng.next_float32(), rng.next_float32())
    point = mi.load_dict({"type": "point_light", "position": [1.0, 2.0, 3.0], "intensity": 2.0})
    ray, weight = point.sample_ray(0.0, 0.5, sample, sample)
    np.testing.assert_allclose(rows(ray.o, count), np.broadcast_to([1.0, 2.0, 3.0], (count, 3)))
    np.testing.assert_allclose(np.linalg.norm(rows(ray.d, count), axis=-1), 1.0, rtol=1e-6)
    np.testing.assert_allclose(rows(weight, count), 8 * np.pi, rtol=1e-6)  # 4 pi * intensity
    spot = mi.load_dict({"type": "spot_light", "direction": [0, 0, 1], "cutoff": 30.0, "exponent": 2.0})
    ray, weight = spot.sample_ray(0.0, 0.5, sample, sample)
    cos_psi = rows(ray.d, count)[:, 2]
    assert (cos_psi >= np.cos(np.radians(30.0)) - 1e-6).all()
    cone_solid_angle = 2 * np.pi * (1 - np.cos(np.radians(30.0)))
    np.testing.assert_allclose(rows(weight, count)[:, 0], cos_psi**2 * cone_solid_angle, rtol=RTOL)
    sun = mi.load_dict({"type": "directional_light", "direction": [0, 0, -1], "scene_radius": 2.0})
    ray, weight = sun.sample_ray(0.0, 0.5, sample, sample)
    np.testing.assert_allclose(rows(ray.d, count), np.broadcast_to([0, 0, -1.0], (count, 3)), atol=1e-7)
    np.testing.assert_allclose(rows(ray.o, count)[:, 2], 2.0, rtol=1e-6)
    np.testing.assert_allclose(rows(weight, count), 4 * np.pi, rtol=1e-6)  # pi r^2 * intensity


def test_traverse_exposes_light_parameters_and_applies_updates(variant):
    spot = mi.load_dict({"type": "spot_light", "direction": [0, 0, -1], "cutoff": 30.0})
    params = mi.traverse(spot)
    assert set(params.keys()) == {"position", "intensity", "attenuation", "shadows", "direction", "cutoff",
                                  "exponent"}
    params["direction"] = mi.Vector3f(0.0, 0.0, 5.0)  # re-normalized
    params["intensity"] = mi.Color3f(2.0, 2.0, 2.0)
    params["position"] = mi.Point3f(0.0, 0.0, -1.0)
    params.update()
    record = sample_direction(spot, np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -3.0]]))
    np.testing.assert_allclose(record["spec"][:, 0], [2.0, 0.0], rtol=RTOL)
    with pytest.raises(ValueError, match="direction"):
        params["direction"] = mi.Vector3f(0.0, 0.0, 0.0)
        params.update()
    sun = mi.load_dict({"type": "directional_light"})
    params = mi.traverse(sun)
    assert set(params.keys()) == {"direction", "intensity", "shadows", "scene_center", "scene_radius"}
    params["direction"] = mi.Vector3f(0.0, 3.0, 0.0)
    params.update()
    np.testing.assert_allclose(sample_direction(sun, np.zeros((1, 3)))["d"], [[0.0, -1.0, 0.0]], atol=1e-7)
    with pytest.raises(Exception, match="Read-Only"):  # mi.SceneParameters raises a bare Exception
        params["shadows"] = True


def floor_scene(camera, light: dict) -> dict:
    """A diffuse floor at z = 0 and a sphere on it, lit by ``light``, under Mitsuba's ``direct``."""
    diffuse = {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.5, 0.7]}}
    return {"type": "scene", "sensor": camera.sensor(), "integrator": {"type": "direct"}, "light": light,
            "floor": {"type": "rectangle", "to_world": mi.ScalarTransform4f().scale(4), "bsdf": diffuse},
            "sphere": {"type": "sphere", "center": [0.5, 0.5, 0.6], "radius": 0.6, "bsdf": diffuse}}


BUILTIN_EQUIVALENTS = {
    "point": ({"type": "point_light", "position": [1.0, -1.0, 2.0], "intensity": [5.0, 4.0, 3.0],
               "attenuation": [0, 0, 1]},
              {"type": "point", "position": [1.0, -1.0, 2.0], "intensity": {"type": "rgb", "value": [5.0, 4.0, 3.0]}}),
    "directional": ({"type": "directional_light", "direction": [-1.0, 1.0, -2.0], "intensity": [2.0, 1.5, 1.0]},
                    {"type": "directional", "direction": [-1.0, 1.0, -2.0],
                     "irradiance": {"type": "rgb", "value": [2.0, 1.5, 1.0]}}),
}


@pytest.mark.parametrize("light", sorted(BUILTIN_EQUIVALENTS))
def test_lights_render_like_builtin_emitters_under_direct(variant, camera, render_image, light):
    ours, theirs = (render_image(floor_scene(camera, spec)) for spec in BUILTIN_EQUIVALENTS[light])
    assert (theirs > 0).mean() > 0.3 and (theirs == 0).any()  # lit, with a shadow or the sky
    np.testing.assert_allclose(ours, theirs, **SAME_OPERATIONS)


def test_hard_spot_renders_like_builtin_spot_with_beam_width_equal_to_cutoff(variant, camera, render_image):
    """Mitsuba's spot with ``beam_width = cutoff_angle`` has a hard edge: ours with exponent 0 matches.

    Seen from straight above, each pixel's floor point is known in closed form, so pixels whose angle
    lies within float32 rounding of the cutoff (where either side is correct) are left out.
    """
    position, target, cutoff = np.array([0.5, -0.5, 2.0]), np.array([-0.2, 0.3, 0.0]), 25.0
    camera.origin, camera.target, camera.up = np.array([0.0, 0.0, 6.0]), np.zeros(3), np.array([0.0, 1.0, 0.0])
    ours = {"type": "spot_light", "position": list(position), "direction": list(target - position),
            "cutoff": cutoff, "exponent": 0.0, "intensity": 5.0, "attenuation": [0, 0, 1]}
    theirs = {"type": "spot", "to_world": mi.ScalarTransform4f().look_at(position, target, [0, 0, 1]),
              "cutoff_angle": cutoff, "beam_width": cutoff, "intensity": 5.0}
    scenes = [floor_scene(camera, light) for light in (ours, theirs)]
    for scene in scenes:
        del scene["sphere"]
    ours_image, theirs_image = (render_image(scene) for scene in scenes)
    rays = camera.ray_directions()
    floor_points = camera.origin + rays * (-camera.origin[2] / rays[..., 2:3])
    to_point = floor_points - position
    axis = (target - position) / np.linalg.norm(target - position)
    psi = np.degrees(np.arccos(np.clip(to_point @ axis / np.linalg.norm(to_point, axis=-1), -1, 1)))
    clear = np.abs(psi - cutoff) > 1e-3
    assert (theirs_image[clear & (psi < cutoff)] > 0).all() and (psi > cutoff).any()
    np.testing.assert_array_equal(ours_image[clear & (psi > cutoff)], 0.0)
    np.testing.assert_allclose(ours_image[clear], theirs_image[clear], rtol=RTOL, atol=1e-7)
