"""The planner's decisions from the scene alone (colour flavour, lights, terms, samples) and the Plan type."""

from __future__ import annotations

import json

import pytest
from plan_scenes import directional, floor, point, sphere

from harness.plan import TERMS, Plan, derive_plan, full_plan, planned_scene, resolve_plan
from harness.scene import load_scene
from harness.scene.catalog import canonical_scene_paths

COLOURED = "[0.9, 0.5, 0.2]"


def material(ka="0.5", kd="0.6", ks="0.3", name="custom") -> str:
    return f"[materials.{name}]\nka = {ka}\nkd = {kd}\nks = {ks}\nn = 20.0\n"


def test_grey_scene_plans_mono(make_scene):
    plan = derive_plan(make_scene(sphere(), point(shadows=False)))
    assert plan.mono
    assert plan.reasons[0].startswith("mono: every colour that contributes is grey")


@pytest.mark.parametrize("where", ["ka", "kd", "ks", "light", "ambient"])
def test_one_coloured_colour_that_contributes_plans_rgb(make_scene, where):
    mats = material(**{where: COLOURED}, name="tinted") if where in ("ka", "kd", "ks") else ""
    light = point(intensity=[30.0, 20.0, 10.0] if where == "light" else 30.0, shadows=False)
    scene = make_scene(sphere(material="tinted" if mats else "grey"), light, materials=mats,
                       ambient=[0.1, 0.2, 0.3] if where == "ambient" else 0.1)
    plan = derive_plan(scene)
    assert not plan.mono
    assert plan.reasons[0].startswith("rgb: ") and "is not grey" in plan.reasons[0]


def test_colour_of_a_skipped_term_does_not_force_rgb(make_scene):
    # Ia = 0: the coloured ka never reaches a pixel, so the image is grey.
    scene = make_scene(sphere(material="tinted"), point(shadows=False), ambient=0.0,
                       materials=material(ka=COLOURED, ks="0.0", name="tinted"))
    plan = derive_plan(scene)
    assert plan.mono and plan.terms == ("diffuse",)


def test_colour_of_an_unused_material_does_not_force_rgb(make_scene):
    scene = make_scene(sphere(), point(shadows=False), materials=material(kd=COLOURED, name="unused"))
    assert derive_plan(scene).mono


@pytest.mark.parametrize(("coefficients", "ambient", "terms", "reason"), [
    ({"ks": "0.0"}, 0.1, ("ambient", "diffuse"), "specular term skipped: ks = 0 in every material"),
    ({"kd": "0.0"}, 0.1, ("ambient", "specular"), "diffuse term skipped: kd = 0 in every material"),
    ({"ka": "0.0"}, 0.1, ("diffuse", "specular"), "ambient term skipped: ka = 0 in every material"),
    ({}, 0.0, ("diffuse", "specular"), "ambient term skipped: Ia = 0"),
])
def test_term_with_zero_coefficients_is_skipped(make_scene, coefficients, ambient, terms, reason):
    scene = make_scene(sphere(material="custom"), point(shadows=False), ambient=ambient,
                       materials=material(**coefficients))
    plan = derive_plan(scene)
    assert plan.terms == terms
    assert reason in plan.reasons


def test_no_material_reflecting_direct_light_leaves_every_light_out(make_scene):
    scene = make_scene(sphere(material="flat"), point(), directional(),
                       materials=material(kd="0.0", ks="0.0", name="flat"))
    plan = derive_plan(scene)
    assert plan.lights == () and plan.light_types == () and plan.shadow_lights == ()
    assert plan.terms == ("ambient",)
    assert "no lights: kd = ks = 0 in every material, nothing reflects direct light" in plan.reasons


def test_zero_intensity_light_is_left_out(make_scene):
    plan = derive_plan(make_scene(sphere(), point(intensity=0.0), directional(shadows=False)))
    assert plan.lights == (1,) and plan.light_types == ("directional",)
    assert "lights[0] (point) left out: zero intensity" in plan.reasons


def test_light_types_list_each_modelled_type_once(make_scene):
    plan = derive_plan(make_scene(sphere(), point(shadows=False), directional(shadows=False),
                                  point(position=(3.0, 3.0, 3.0), shadows=False)))
    assert plan.lights == (0, 1, 2) and plan.light_types == ("directional", "point")


def test_one_sample_at_the_pixel_centre_unless_anti_aliasing_is_asked(make_scene):
    scene = make_scene(sphere(), point(shadows=False))
    assert derive_plan(scene).samples_per_pixel == 1
    assert any(r.startswith("1 sample at the pixel centre") for r in derive_plan(scene, "raster").reasons)
    assert derive_plan(scene, "raster", samples_per_pixel=9).samples_per_pixel == 9


def test_full_plan_models_everything(make_scene):
    scene = make_scene(sphere(material="custom"), point(intensity=0.0), directional(shadows=False),
                       ambient=0.0, materials=material(ks="0.0"))
    plan = full_plan(scene)
    assert not plan.mono and plan.terms == TERMS
    assert plan.lights == (0, 1) and plan.shadow_lights == (0,)
    assert plan.not_applied == ()


def test_raster_plan_lists_the_decisions_it_cannot_switch(make_scene):
    scene = make_scene(sphere(material="custom"), point(shadows=False), materials=material(ks="0.0"))
    plan = derive_plan(scene, "raster")
    assert plan.mono and plan.terms == ("ambient", "diffuse")
    assert plan.not_applied == ("mono", "specular")
    assert "mono not applied: the rasterizer always shades three channels" in plan.reasons


def test_raster_without_lights_really_skips_diffuse_and_specular(make_scene):
    # No light: the rasterizer's light loop is empty, so those two terms are not in ``not_applied``.
    plan = derive_plan(make_scene(sphere(), ambient=0.0), "raster")
    assert plan.terms == () and plan.not_applied == ("mono", "ambient")


def test_plan_round_trips_through_json(make_scene):
    plan = derive_plan(make_scene(floor(), sphere(), directional()))
    data = json.loads(json.dumps(plan.to_dict()))
    assert isinstance(data["reasons"], list)
    assert Plan.from_dict(data) == plan


def test_plan_from_dict_names_missing_and_unknown_fields(make_scene):
    data = derive_plan(make_scene(sphere())).to_dict()
    del data["mono"]
    data["colour"] = "grey"
    with pytest.raises(ValueError, match=r"plan: .*missing \['mono'\], unknown \['colour'\]"):
        Plan.from_dict(data)


def test_plan_is_frozen(make_scene):
    plan = derive_plan(make_scene(sphere()))
    with pytest.raises(AttributeError):
        plan.mono = False


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"backend": "opengl"}, "backend: must be one of"),
    ({"backend": "mitsuba", "geometry": "voxels"}, "geometry: must be one of"),
    ({"backend": "raster", "geometry": "analytic"}, "geometry: the rasterizer renders meshes only"),
    ({"backend": "mitsuba", "samples_per_pixel": 4}, "samples_per_pixel: Mitsuba's local model"),
    ({"backend": "raster", "samples_per_pixel": 2}, "samples_per_pixel: the rasterizer samples a K x K grid"),
    ({"backend": "raster", "samples_per_pixel": 0}, "samples_per_pixel: must be an integer >= 1"),
])
def test_bad_arguments_name_the_parameter(make_scene, kwargs, message):
    with pytest.raises(ValueError, match=message):
        derive_plan(make_scene(sphere()), **kwargs)


def test_resolve_rejects_a_plan_of_another_scene_backend_or_geometry(make_scene):
    scene, other = make_scene(sphere()), make_scene(sphere(radius=0.5))
    plan = derive_plan(scene)
    assert resolve_plan(plan, scene, "mitsuba") is plan
    with pytest.raises(ValueError, match="plan: derived for another scene"):
        resolve_plan(plan, other, "mitsuba")
    with pytest.raises(ValueError, match="plan: derived for backend 'mitsuba', rendering with 'raster'"):
        resolve_plan(plan, scene, "raster")
    with pytest.raises(ValueError, match="plan: derived for geometry 'analytic', rendering with 'mesh'"):
        resolve_plan(plan, scene, "mitsuba", geometry="mesh")
    with pytest.raises(ValueError, match="plan: must be one of"):
        resolve_plan("cheap", scene, "mitsuba")


def test_planned_scene_keeps_only_the_plans_lights_and_shadow_rays(make_scene):
    scene = make_scene(sphere(smooth=False), point(intensity=0.0), directional())
    planned = planned_scene(scene, derive_plan(scene, "raster"))
    assert len(planned.lights) == 1 and planned.lights[0].type == "directional"
    assert not planned.lights[0].shadows  # a faceted sphere alone cannot shadow itself where N·L > 0
    assert planned.objects == scene.objects and planned.camera == scene.camera


def test_every_canonical_scene_has_a_plan_with_a_reason_per_decision():
    for path in canonical_scene_paths():
        scene = load_scene(path)
        for backend in ("mitsuba", "raster"):
            plan = derive_plan(scene, backend)
            # colour, lights (or their absence), three terms, samples; plus one per light asking for shadows
            asking = sum(scene.lights[i].shadows for i in plan.lights)
            assert len(plan.reasons) >= 6 + asking + len(plan.not_applied), (scene.name, plan.reasons)
