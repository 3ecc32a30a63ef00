"""``phong_integrator`` against the seed's model in float64 NumPy, and against Mitsuba's integrators.

The closed forms here take the hit positions and shading normals from the integrator's AOVs and the view
directions from the camera model (float64), and evaluate
``I = ka Ia + sum Ip att (kd max(N.L, 0) + ks s)`` with ``s = cos^n(alpha)`` for ``cos(alpha) > 0``.
Tolerances come from the error model (:mod:`harness.shading.error_model`, Mitsuba's float32 precision) at the
same hit points: the film, each term's AOV and the closed form must all lie in its intervals
(:func:`assert_in_model`).
"""

from __future__ import annotations

import mitsuba as mi
import numpy as np
import pytest

from harness.plugins.phong_integrator import aov_names, channel_names
from harness.scene import model as m
from harness.shading import error_model as E
from harness.shading.visibility import uncertain_visibility

#: The film is the sum of the three terms in float32: two more roundings of the total.
SUM_ROUNDING = 1 + 2 * E.UNIT_ROUNDOFF["float32"]
#: Where the same float32 operations run in a different order (Mitsuba's ``direct`` integrator against ours,
#: the AOV-free path against the AOV one): a few float32 roundings of each value.
SAME_OPERATIONS = dict(rtol=8 * E.UNIT_ROUNDOFF["float32"], atol=2 * E.UNIT_ROUNDOFF["float32"])

MATERIAL = {"ka": (0.1, 0.2, 0.3), "kd": (0.5, 0.4, 0.3), "ks": (0.3, 0.35, 0.4), "n": 20.0}
AMBIENT = (0.2, 0.25, 0.3)


def phong_bsdf(**overrides) -> dict:
    params = dict(MATERIAL, **overrides)
    return {"type": "phong", **{k: list(v) if isinstance(v, tuple) else v for k, v in params.items()}}


def sphere_scene(camera, lights: dict, bsdf: dict | None = None, **shapes) -> dict:
    scene = {"type": "scene", "sensor": camera.sensor(),
             "sphere": {"type": "sphere", "center": [0, 0, 0], "radius": 1.0, "bsdf": bsdf or phong_bsdf()}}
    return dict(scene, **lights, **shapes)


def stack(channels: dict, prefix: str, suffixes: str = "RGB") -> np.ndarray:
    return np.stack([channels[f"{prefix}.{s}"] for s in suffixes], axis=-1)


def film_rgb(channels: dict) -> np.ndarray:
    return np.stack([channels[c] for c in "RGB"], axis=-1)


def hit_geometry(channels: dict, camera):
    """Covered-pixel mask, positions, normals and unit view directions (towards the camera)."""
    covered = channels["depth"] > 0
    return covered, stack(channels, "position", "XYZ"), stack(channels, "normal", "XYZ"), -camera.ray_directions()


def cos_power(one_minus_cos: np.ndarray, exponent: float) -> np.ndarray:
    positive = one_minus_cos < 1
    return np.where(positive, np.exp(exponent * np.log1p(-np.where(positive, one_minus_cos, 0))), 0.0)


def phong_oracle(normal, view, lights, ka=MATERIAL["ka"], kd=MATERIAL["kd"], ks=MATERIAL["ks"],
                 n=MATERIAL["n"], ambient=AMBIENT) -> np.ndarray:
    """The seed's model in float64. ``lights``: list of ``(L, Ip * att)`` arrays over the image."""
    result = np.broadcast_to(np.multiply(ka, ambient), normal.shape).copy()
    for to_light, irradiance in lights:
        cos_theta = np.sum(normal * to_light, axis=-1, keepdims=True)
        mirrored = 2 * cos_theta * normal - to_light
        s = cos_power(np.sum((mirrored - view) ** 2, axis=-1, keepdims=True) / 2, n)
        result += np.where(cos_theta > 0, irradiance * (np.multiply(kd, cos_theta) + np.multiply(ks, s)), 0)
    return result


def _rgb(value) -> tuple[float, float, float]:
    return tuple(float(v) for v in np.broadcast_to(np.asarray(value, dtype=np.float64), 3))


def model_scene(camera, lights, *, ka=MATERIAL["ka"], kd=MATERIAL["kd"], ks=MATERIAL["ks"], n=MATERIAL["n"],
                ambient=AMBIENT, floor: m.Rectangle | None = None) -> m.Scene:
    """The test's scene in the harness's model (for the error model): the unit sphere, optionally a floor with
    the same material, the lights given as model lights."""
    cam = m.Camera(origin=tuple(camera.origin), target=tuple(camera.target), up=tuple(camera.up), fov=camera.fov,
                   width=camera.width, height=camera.height, near=camera.near_clip)
    material = m.Material("m", ka=_rgb(ka), kd=_rgb(kd), ks=_rgb(ks), n=float(n))
    objects = (m.Sphere(name="sphere", material="m", smooth=True, index=0),) + ((floor,) if floor else ())
    return m.Scene("plugin test", "plugin test", cam, _rgb(ambient), {"m": material}, objects, tuple(lights))


def assert_in_model(channels: dict, scene: m.Scene, where=None, closed_form=None, visibility=None) -> E.TermBounds:
    """The film, each term's AOV and the test's own ``closed_form`` (H, W, 3) in the error model's intervals at
    the render's hit points (``where``: default every covered pixel; the object from ``object_id``)."""
    where = channels["depth"] > 0 if where is None else where
    ids = np.rint(channels["object_id"][where]).astype(np.int64) - 1
    mono = "Y" in channels
    bounds = E.term_bounds(scene, stack(channels, "position", "XYZ")[where], stack(channels, "normal", "XYZ")[where],
                           ids, E.MITSUBA, visibility=visibility)
    low, high = bounds.low.sum(axis=1) / SUM_ROUNDING, bounds.high.sum(axis=1) * SUM_ROUNDING
    film = channels["Y"][where][:, None] if mono else film_rgb(channels)[where]
    channel = slice(0, 1) if mono else slice(None)
    assert np.all((low[:, channel] <= film) & (film <= high[:, channel])), "film outside the error model"
    for k, term in enumerate(("ambient", "diffuse", "specular")):
        if f"{term}.{'Y' if mono else 'R'}" in channels:
            value = stack(channels, term, "Y" if mono else "RGB")[where]
            assert np.all((bounds.low[:, k, channel] <= value) & (value <= bounds.high[:, k, channel])), term
    if closed_form is not None:
        expected = closed_form[where][:, channel]
        assert np.all((low[:, channel] <= expected) & (expected <= high[:, channel])), "closed form outside"
    return bounds


def directional_light(direction, intensity, points):
    """float64 ``(L, Ip)`` of a directional light at ``points`` (H, W, 3)."""
    direction = np.asarray(direction, dtype=np.float64)
    return np.broadcast_to(-direction / np.linalg.norm(direction), points.shape), np.asarray(intensity)


def point_light(position, intensity, attenuation, points):
    """float64 ``(L, Ip att)`` of a point light at ``points`` (H, W, 3)."""
    offset = np.asarray(position) - points
    distance = np.linalg.norm(offset, axis=-1, keepdims=True)
    c0, c1, c2 = attenuation
    return offset / distance, np.asarray(intensity) / (c0 + c1 * distance + c2 * distance**2)


def test_directional_light_on_sphere_matches_phong_closed_form(variant, camera, render_phong):
    direction, intensity = (-1.0, 2.0, -1.5), (1.5, 1.2, 0.9)
    lights = {"sun": {"type": "directional_light", "direction": list(direction), "intensity": list(intensity)}}
    channels = render_phong(sphere_scene(camera, lights), ambient=list(AMBIENT))
    covered, position, normal, view = hit_geometry(channels, camera)
    expected = phong_oracle(normal, view, [directional_light(direction, intensity, position)])
    image = film_rgb(channels)
    assert covered.any() and not covered.all()
    sun = m.DirectionalLight(intensity=intensity, shadows=False, direction=direction)
    assert_in_model(channels, model_scene(camera, [sun]), closed_form=expected)
    np.testing.assert_array_equal(image[~covered], 0.0)


def test_point_light_attenuation_matches_closed_form(variant, camera, render_phong):
    position, intensity, attenuation = (1.5, -2.0, 2.0), (4.0, 3.0, 2.0), (0.5, 0.3, 0.1)
    lights = {"lamp": {"type": "point_light", "position": list(position), "intensity": list(intensity),
                       "attenuation": list(attenuation)}}
    channels = render_phong(sphere_scene(camera, lights), ambient=list(AMBIENT))
    covered, points, normal, view = hit_geometry(channels, camera)
    expected = phong_oracle(normal, view, [point_light(position, intensity, attenuation, points)])
    lamp = m.PointLight(intensity=intensity, shadows=False, position=position, attenuation=attenuation)
    assert_in_model(channels, model_scene(camera, [lamp]), closed_form=expected)


def test_spot_light_is_zero_outside_cutoff_and_falls_off_inside(variant, camera, render_phong):
    position, target, cutoff, exponent = np.array([0.0, -3.0, 2.0]), np.array([0.3, 0.0, 0.3]), 12.0, 5.0
    intensity, attenuation = (6.0, 5.0, 4.0), (0.0, 0.0, 1.0)
    lights = {"spot": {"type": "spot_light", "position": list(position), "direction": list(target - position),
                       "cutoff": cutoff, "exponent": exponent, "intensity": list(intensity),
                       "attenuation": list(attenuation)}}
    channels = render_phong(sphere_scene(camera, lights))
    covered, points, normal, view = hit_geometry(channels, camera)
    to_light, irradiance = point_light(position, intensity, attenuation, points)
    axis = (target - position) / np.linalg.norm(target - position)
    cos_psi = np.sum(-to_light * axis, axis=-1, keepdims=True)
    psi = np.degrees(np.arccos(np.clip(cos_psi, -1, 1)))
    inside = psi <= cutoff
    expected = phong_oracle(normal, view, [(to_light, irradiance * np.where(inside, cos_psi**exponent, 0))],
                            ambient=(0, 0, 0))
    spot = m.SpotLight(intensity=intensity, shadows=False, position=tuple(position), attenuation=attenuation,
                       direction=tuple(target - position), cutoff=cutoff, exponent=exponent)
    # Pixels within float32 rounding of the cone's edge are the model's threshold: either side is right there.
    bounds = assert_in_model(channels, model_scene(camera, [spot], ambient=0.0), closed_form=expected)
    clear = np.zeros_like(covered)
    clear[covered] = ~bounds.threshold
    lit = film_rgb(channels).sum(axis=-1) > 0
    assert (clear & inside[..., 0] & lit).any() and (clear & ~inside[..., 0]).any()
    assert bounds.threshold.sum() <= 0.02 * covered.sum()
    np.testing.assert_array_equal(film_rgb(channels)[clear & ~inside[..., 0]], 0.0)


def test_ambient_only_image_is_ka_times_ia_on_covered_pixels(variant, camera, render_phong):
    channels = render_phong(sphere_scene(camera, {}), ambient=list(AMBIENT))
    covered = channels["depth"] > 0
    product = np.float32(MATERIAL["ka"]) * np.float32(AMBIENT)  # one float32 multiply, as in the renderer
    assert covered.any() and not covered.all()
    np.testing.assert_array_equal(film_rgb(channels)[covered], np.broadcast_to(product, (covered.sum(), 3)))
    np.testing.assert_array_equal(film_rgb(channels)[~covered], 0.0)


SHADOW_LIGHTS = {
    "directional": {"type": "directional_light", "direction": [0.3, 0.2, -1.0], "intensity": 1.0},
    "point": {"type": "point_light", "position": [0.4, -0.3, 2.5], "intensity": 6.0, "attenuation": [0, 0, 1]},
}


def model_light(light: dict, shadows: bool) -> m.Light:
    """A light of SHADOW_LIGHTS in the harness's model."""
    if light["type"] == "directional_light":
        return m.DirectionalLight(intensity=_rgb(light["intensity"]), shadows=shadows, direction=light["direction"])
    return m.PointLight(intensity=_rgb(light["intensity"]), shadows=shadows, position=light["position"],
                        attenuation=light["attenuation"])


@pytest.mark.parametrize("kind", sorted(SHADOW_LIGHTS))
def test_shadows_block_light_only_when_enabled(variant, camera, render_phong, kind):
    """Without shadows every floor pixel is lit; with them, the floor is in the error model's interval with the
    oracle's shadow rays, and where the sphere surely blocks the light it is exactly ka·Ia."""
    light = SHADOW_LIGHTS[kind]
    camera.origin = np.array([0.0, -5.0, 3.0])
    floor = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -1.5]).scale(4),
             "bsdf": phong_bsdf(object_id=1)}
    unshadowed, shadowed = (render_phong(sphere_scene(camera, {"light": dict(light, shadows=flag)}, floor=floor),
                                         ambient=list(AMBIENT)) for flag in (False, True))
    on_floor = unshadowed["object_id"] == 2
    plane = m.Rectangle(name="floor", material="m", smooth=True, index=1, center=(0.0, 0.0, -1.5),
                        normal=(0.0, 0.0, 1.0), size=(8.0, 8.0))
    lit_scene = model_scene(camera, [model_light(light, False)], floor=plane)
    assert_in_model(unshadowed, lit_scene, where=on_floor)
    shadow_scene = model_scene(camera, [model_light(light, True)], floor=plane)
    visibility = uncertain_visibility(shadow_scene)
    bounds = assert_in_model(shadowed, shadow_scene, where=on_floor, visibility=visibility)
    points = stack(shadowed, "position", "XYZ")[on_floor]
    lit, certain = visibility.uncertain(shadow_scene.lights[0], points, *_to_light(shadow_scene.lights[0], points),
                                        stack(shadowed, "normal", "XYZ")[on_floor])
    in_shadow, in_light = certain & ~lit, certain & lit
    assert in_shadow.sum() > 3 and in_light.sum() > 3 and bounds.threshold.mean() < 0.05
    ambient_only = np.float32(MATERIAL["ka"]) * np.float32(AMBIENT)
    np.testing.assert_array_equal(film_rgb(shadowed)[on_floor][in_shadow],
                                  np.broadcast_to(ambient_only, (in_shadow.sum(), 3)))


def _to_light(light: m.Light, points: np.ndarray):
    """(unit direction to the light, distance) at ``points``, as the oracle's shadow test takes them."""
    from harness.shading import light_at

    to_light, _, dist = light_at(light, points)
    return to_light, dist


def test_camera_rays_pass_through_pixel_centres(variant, camera, render_phong):
    backdrop = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 5, 0]).rotate([1, 0, 0], 90)
                .scale(50)}
    channels = render_phong(sphere_scene(camera, {}, backdrop=backdrop))
    covered, points, _, _ = hit_geometry(channels, camera)
    directions = points - camera.origin
    distance = np.linalg.norm(directions, axis=-1)
    assert covered.all()
    # float32 hit points ~10 units away: ~1e-6 direction error; a 1/10-pixel offset would be ~1.5e-3
    np.testing.assert_allclose((directions / distance[..., None]), camera.ray_directions(), atol=1e-5)
    np.testing.assert_allclose(channels["depth"], camera.ray_distances(points), rtol=1e-6)


def test_image_is_the_sum_of_ambient_diffuse_and_specular_aovs(variant, camera, render_phong):
    lights = {"sun": {"type": "directional_light", "direction": [-1.0, 2.0, -1.5], "intensity": 1.5},
              "lamp": {"type": "point_light", "position": [1.5, -2.0, 2.0], "intensity": 3.0}}
    channels = render_phong(sphere_scene(camera, lights), ambient=list(AMBIENT))
    covered, points, normal, view = hit_geometry(channels, camera)
    terms = [stack(channels, term) for term in ("ambient", "diffuse", "specular")]
    total = sum(terms)
    # The film is that sum, rounded twice in float32 (in whatever order the integrator adds).
    assert np.all(np.abs(film_rgb(channels) - total) <= 2 * E.UNIT_ROUNDOFF["float32"] * np.abs(total) + 1e-45)
    zero = (0, 0, 0)
    sources = [directional_light((-1.0, 2.0, -1.5), 1.5, points), point_light((1.5, -2, 2), 3.0, (1, 0, 0), points)]
    expected = {"ambient": phong_oracle(normal, view, []),
                "diffuse": phong_oracle(normal, view, sources, ks=zero, ambient=zero),
                "specular": phong_oracle(normal, view, sources, kd=zero, ambient=zero)}
    scene = model_scene(camera, [m.DirectionalLight(intensity=_rgb(1.5), shadows=False, direction=(-1.0, 2.0, -1.5)),
                                 m.PointLight(intensity=_rgb(3.0), shadows=False, position=(1.5, -2.0, 2.0),
                                              attenuation=(1.0, 0.0, 0.0))])
    bounds = assert_in_model(channels, scene)
    for k, term in enumerate(("ambient", "diffuse", "specular")):
        closed = expected[term][covered]
        assert np.all((bounds.low[:, k] <= closed) & (closed <= bounds.high[:, k])), term


def test_geometry_aovs_give_depth_normal_position_and_object_id(variant, camera, render_phong):
    floor = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -1]).scale(20),
             "bsdf": {"type": "diffuse"}}
    channels = render_phong(sphere_scene(camera, {}, bsdf=phong_bsdf(object_id=6), floor=floor))
    _, points, normal, _ = hit_geometry(channels, camera)
    on_sphere = np.abs(np.linalg.norm(points, axis=-1) - 1) < 1e-5
    on_floor = np.abs(points[..., 2] + 1) < 1e-5
    assert on_sphere.any() and on_floor.any() and not (on_sphere & on_floor).any()
    np.testing.assert_array_equal(channels["object_id"][on_sphere], 7.0)  # object_id + 1
    np.testing.assert_array_equal(channels["object_id"][on_floor], 1.0)  # a BSDF without object_id
    np.testing.assert_allclose(normal[on_sphere], points[on_sphere], atol=1e-5)
    np.testing.assert_allclose(normal[on_floor], np.broadcast_to([0, 0, 1.0], (on_floor.sum(), 3)), atol=1e-7)
    hit = on_sphere | on_floor
    np.testing.assert_allclose(channels["depth"][hit], camera.ray_distances(points)[hit], rtol=1e-6)
    np.testing.assert_array_equal(channels["depth"][~hit], 0.0)


def test_misses_are_zero_in_every_channel(variant, camera, render_phong):
    camera.target = np.array([0.0, -4.0, 10.0])  # looking straight up, away from the sphere
    channels = render_phong(sphere_scene(camera, {"sun": {"type": "directional_light"}}), ambient=1.0)
    for name, values in channels.items():
        np.testing.assert_array_equal(values, 0.0, err_msg=name)


def test_channel_layout_matches_the_film_and_aov_names(variant, camera):
    scene = mi.load_dict(sphere_scene(camera, {}) | {"integrator": {"type": "phong_integrator"}})
    for pixel_format in ("rgb", "rgba"):
        film = mi.load_dict(dict(camera.sensor()["film"], pixel_format=pixel_format))
        sensor = mi.load_dict(dict(camera.sensor(), film=film))
        mi.render(scene, sensor=sensor)
        bitmap = sensor.film().bitmap()
        names = [bitmap.struct_()[k].name for k in range(bitmap.channel_count())]
        assert names == channel_names(pixel_format=pixel_format)
    assert channel_names("path", pixel_format="rgb") == ["R", "G", "B", *aov_names("path")]
    assert aov_names("path") == ["depth", "normal.X", "normal.Y", "normal.Z", "position.X", "position.Y",
                                 "position.Z", "object_id"]
    assert channel_names(aovs=False) == ["R", "G", "B"]


def test_aovs_false_returns_only_the_film_channels(variant, camera, render_phong):
    lights = {"sun": {"type": "directional_light", "direction": [-1.0, 2.0, -1.5]}}
    with_aovs = render_phong(sphere_scene(camera, lights), ambient=list(AMBIENT))
    without = render_phong(sphere_scene(camera, lights), ambient=list(AMBIENT), aovs=False)
    assert list(without) == ["R", "G", "B"]
    np.testing.assert_allclose(film_rgb(without), film_rgb(with_aovs), **SAME_OPERATIONS)


def direct_comparison_scene(camera, emitter: dict, bsdf: dict) -> dict:
    floor = {"type": "rectangle", "to_world": mi.ScalarTransform4f().translate([0, 0, -1]).scale(3), "bsdf": bsdf}
    return sphere_scene(camera, {"light": emitter}, bsdf=bsdf, floor=floor)


LIGHTS_WITH_SHADOWS = {
    "point": {"type": "point_light", "position": [1.0, -1.0, 2.0], "intensity": 5.0, "attenuation": [0, 0, 1],
              "shadows": True},
    "spot": {"type": "spot_light", "position": [1.0, -1.0, 2.0], "direction": [-1.0, 1.0, -2.0], "cutoff": 30.0,
             "exponent": 3.0, "intensity": 5.0, "attenuation": [0, 0, 1], "shadows": True},
    "directional": {"type": "directional_light", "direction": [-1.0, 1.0, -2.0], "intensity": 2.0,
                    "shadows": True},
}


@pytest.mark.parametrize("light", sorted(LIGHTS_WITH_SHADOWS))
def test_phong_integrator_equals_builtin_direct_on_diffuse_scene(variant, camera, render_phong, render_image,
                                                                 light):
    scene = direct_comparison_scene(camera, LIGHTS_WITH_SHADOWS[light],
                                    {"type": "diffuse", "reflectance": {"type": "rgb", "value": [0.3, 0.5, 0.7]}})
    ours = film_rgb(render_phong(scene))
    theirs = render_image(dict(scene, integrator={"type": "direct"}))
    assert (theirs > 0).any()
    np.testing.assert_allclose(ours, theirs, **SAME_OPERATIONS)


def test_path_mode_with_depth_two_equals_direct_mode_without_ambient(variant, camera, render_phong):
    lights = {"light": LIGHTS_WITH_SHADOWS["point"], "sun": LIGHTS_WITH_SHADOWS["directional"]}
    scene = direct_comparison_scene(camera, lights["light"], phong_bsdf(mode="normalized", kd=(0.5, 0.4, 0.3),
                                                                        ks=(0.3, 0.3, 0.3)))
    scene["sun"] = lights["sun"]
    phong = render_phong(scene)
    path = render_phong(scene, mode="path", max_depth=2)
    assert list(path) == channel_names("path")
    np.testing.assert_allclose(film_rgb(path), film_rgb(phong), **SAME_OPERATIONS)
    for name in aov_names("path"):
        np.testing.assert_array_equal(path[name], phong[name], err_msg=name)


def test_path_mode_with_depth_one_is_black(variant, camera, render_phong):
    scene = direct_comparison_scene(camera, LIGHTS_WITH_SHADOWS["point"], phong_bsdf(mode="normalized"))
    np.testing.assert_array_equal(film_rgb(render_phong(scene, mode="path", max_depth=1)), 0.0)


def test_path_mode_converges_to_builtin_path_tracer(jit_variant, camera, render_phong, render_image):
    """Same expectation: our normalized Phong with ks = 0 is Mitsuba's ``diffuse`` with R = kd."""
    spp, depth = 256, 4
    light = dict(LIGHTS_WITH_SHADOWS["point"], type="point")
    del light["attenuation"], light["shadows"]
    ours = direct_comparison_scene(camera, LIGHTS_WITH_SHADOWS["point"],
                                   phong_bsdf(mode="normalized", kd=(0.8, 0.6, 0.4), ks=(0, 0, 0)))
    theirs = direct_comparison_scene(camera, light, {"type": "diffuse", "reflectance":
                                                     {"type": "rgb", "value": [0.8, 0.6, 0.4]}})
    for scene in (ours, theirs):
        scene["sensor"]["sampler"] = {"type": "independent", "sample_count": spp}
    ours_image = film_rgb(render_phong(ours, mode="path", max_depth=depth))
    theirs_image = render_image(dict(theirs, integrator={"type": "path", "max_depth": depth}))
    # image means of 48^2 pixels x 256 spp: Monte Carlo noise well below 1 %
    np.testing.assert_allclose(ours_image.mean(axis=(0, 1)), theirs_image.mean(axis=(0, 1)), rtol=1e-2)
    direct_only = film_rgb(render_phong(ours, mode="path", max_depth=2))
    assert (ours_image.mean(axis=(0, 1)) > 1.02 * direct_only.mean(axis=(0, 1))).all()  # indirect light counts


def test_mono_variant_renders_a_grey_scene_by_the_closed_form(mono_variant, camera, render_phong):
    grey = phong_bsdf(ka=0.2, kd=0.5, ks=0.3)
    lights = {"lamp": {"type": "point_light", "position": [1.5, -2.0, 2.0], "intensity": 3.0,
                       "attenuation": [0.5, 0.3, 0.1]}}
    mono = render_phong(sphere_scene(camera, lights, bsdf=grey), ambient=0.5)
    assert list(mono)[:4] == ["Y", "ambient.Y", "diffuse.Y", "specular.Y"]
    covered, points, normal, view = hit_geometry(mono, camera)
    expected = phong_oracle(normal, view, [point_light((1.5, -2.0, 2.0), 3.0, (0.5, 0.3, 0.1), points)],
                            ka=0.2, kd=0.5, ks=0.3, ambient=0.5)
    lamp = m.PointLight(intensity=_rgb(3.0), shadows=False, position=(1.5, -2.0, 2.0), attenuation=(0.5, 0.3, 0.1))
    assert_in_model(mono, model_scene(camera, [lamp], ka=0.2, kd=0.5, ks=0.3, ambient=0.5), closed_form=expected)


def test_non_delta_emitters_are_rejected(variant, camera, render_phong):
    # JIT variants: mi.render wraps the ValueError raised while tracing into a RuntimeError
    with pytest.raises((ValueError, RuntimeError)) as info:
        render_phong(sphere_scene(camera, {"sky": {"type": "constant"}}))
    error = info.value
    while not isinstance(error, ValueError) and error.__cause__ is not None:
        error = error.__cause__
    assert isinstance(error, ValueError) and "only delta lights" in str(error)


def test_ambient_update_through_traverse_changes_the_image(variant, camera):
    scene = mi.load_dict(sphere_scene(camera, {}) | {"integrator": {"type": "phong_integrator", "ambient": 1.0}})
    integrator = scene.integrator()
    params = mi.traverse(integrator)
    assert set(params.keys()) == {"ambient", "max_depth"}
    params["ambient"] = mi.Color3f(2.0, 3.0, 4.0)
    params.update()
    image = np.asarray(mi.render(scene), dtype=np.float64)
    covered = image[..., channel_names().index("depth")] > 0
    np.testing.assert_allclose(image[covered][:, :3], np.broadcast_to(np.multiply(MATERIAL["ka"], (2, 3, 4)),
                                                                      (covered.sum(), 3)), rtol=1e-6)
    with pytest.raises(ValueError, match="ambient"):
        params["ambient"] = mi.Color3f(-1.0, 0.0, 0.0)
        params.update()
