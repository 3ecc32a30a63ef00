"""Rendering with the minimal plan gives the image of the full plan, and what the plan keeps is needed.

Tolerances: a plan in rgb skips only terms that are exactly 0 and shadow rays that hit nothing, so its
image equals the full one bit for bit. A mono plan renders one channel from the colours' luminances
``0.212671 R + 0.715160 G + 0.072169 B``; for a grey colour that is the colour itself up to float32
rounding of the weights and products (measured: at most 1 ulp on every canonical scene), so the mono
image equals each channel of the full one within :data:`MONO_RTOL` (4 ulps of float32) and no absolute
slack: zeros stay exactly zero.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from environment_support import require_llvm
from plan_scenes import floor, point, sphere

from harness.mitsuba.render import render_scene
from harness.plan import derive_plan, full_plan
from harness.raster import render as rasterize
from harness.scene import loads
from harness.scene.catalog import CANONICAL_SCENES

MONO_RTOL = 4 * 2.0**-23
#: The colour AOVs, compared like the image; the geometric AOVs do not depend on the plan at all.
TERM_AOVS = ("ambient", "diffuse", "specular")


def small_canonical(scenes_dir, name, width=64, height=48):
    text = (scenes_dir / f"{name}.toml").read_text().replace("width = 160", f"width = {width}")
    return loads(text.replace("height = 120", f"height = {height}"), scenes_dir / f"{name}.toml")


def assert_same_image(minimal, full, mono: bool):
    if mono:
        np.testing.assert_allclose(minimal, full, rtol=MONO_RTOL, atol=0)
    else:
        np.testing.assert_array_equal(minimal, full)


@pytest.mark.parametrize("geometry", ["analytic", "mesh"])
@pytest.mark.parametrize("name", [*CANONICAL_SCENES, "blinn_sphere"])
def test_minimal_plan_renders_the_full_image_in_mitsuba(scenes_dir, name, geometry):
    scene = small_canonical(scenes_dir, name)
    full = render_scene(scene, geometry=geometry, plan="full")
    minimal = render_scene(scene, geometry=geometry, plan="minimal")
    expected = derive_plan(scene, geometry=geometry)
    assert (minimal.plan.terms, minimal.plan.lights, minimal.plan.shadow_lights) == (
        expected.terms, expected.lights, expected.shadow_lights)
    mono = minimal.plan.mono
    if mono:
        assert minimal.variant.endswith("_mono")
        # A grey scene's rgb render is grey: its three channels are equal, bit for bit.
        np.testing.assert_array_equal(full.rgb[..., 0], full.rgb[..., 1])
        np.testing.assert_array_equal(full.rgb[..., 0], full.rgb[..., 2])
    assert_same_image(minimal.rgb, full.rgb, mono)
    for key, value in full.aovs.items():
        assert_same_image(minimal.aovs[key], value, mono and key in TERM_AOVS)


def render_raster(scene, plan):
    """The rasterizer's frame under ``plan`` and the plan it says it rendered with."""
    result = rasterize(scene, plan=plan)
    return result, result.plan


@pytest.mark.parametrize("name", [*CANONICAL_SCENES, "blinn_sphere"])
def test_minimal_plan_renders_the_full_image_in_the_rasterizer(scenes_dir, name):
    scene = small_canonical(scenes_dir, name)
    full, full_used = render_raster(scene, "full")
    minimal, minimal_used = render_raster(scene, "minimal")
    assert full_used == full_plan(scene, "raster") and minimal_used == derive_plan(scene, "raster")
    np.testing.assert_array_equal(minimal.rgb, full.rgb)
    for key, value in full.aovs.items():
        np.testing.assert_array_equal(minimal.aovs[key], value)


def test_full_raster_plan_is_the_plain_rasterizer(scenes_dir):
    scene = small_canonical(scenes_dir, "directional_scene")
    np.testing.assert_array_equal(render_raster(scene, "full")[0].rgb, rasterize(scene).rgb)


@pytest.mark.parametrize("parts", [
    (sphere(), point()),
    (sphere(center=(-1.5, 0.0, 0.0), radius=0.5), sphere(center=(1.5, 0.0, 0.0), radius=0.5),
     point(position=(0.0, 0.0, 10.0))),
    (floor(normal=(0.0, -1.0, 0.0)), sphere(center=(0.0, 1.5, 0.0), radius=0.5),
     point(position=(0.0, 4.0, 0.0))),
], ids=["one-sphere", "two-spheres-lit-from-the-front", "floor-lit-from-behind"])
def test_dropped_shadow_rays_change_no_pixel(make_scene, parts):
    scene = make_scene(*parts, width=64, height=48)
    minimal = render_scene(scene, plan="minimal")
    assert minimal.plan.shadow_lights == () and full_plan(scene).shadow_lights == (0,)
    full = render_scene(scene, plan="full")
    assert_same_image(minimal.rgb, full.rgb, minimal.plan.mono)
    assert (full.aovs["diffuse"] > 0).any()  # the light reaches the image: there was something to lose


def test_faceted_sphere_drops_shadow_rays_in_the_rasterizer_without_changing_a_pixel(make_scene):
    scene = make_scene(sphere(tessellation=8, smooth=False), point(position=(4.0, 3.0, 1.0)), width=64,
                       height=48)
    minimal, used = render_raster(scene, "minimal")
    assert used.shadow_lights == ()
    np.testing.assert_array_equal(minimal.rgb, render_raster(scene, "full")[0].rgb)


def without_shadow_rays(plan):
    return replace(plan, shadow_lights=())


def test_shadow_rays_kept_under_a_sphere_are_needed(make_scene):
    scene = make_scene(floor(), sphere(center=(0.0, 1.5, 0.0)), point(position=(0.5, 6.0, 0.3)), width=64,
                       height=48)
    minimal = render_scene(scene, plan="minimal")
    assert minimal.plan.shadow_lights == (0,)
    unshadowed = render_scene(scene, plan=without_shadow_rays(minimal.plan))
    assert (np.abs(unshadowed.rgb - minimal.rgb).max(axis=-1) > 0.01).sum() > 50


def test_shadow_rays_kept_for_a_smooth_mesh_sphere_are_needed_at_its_terminator(make_scene):
    # The interpolated normal faces the light where the facet does not: the mesh shadows itself there.
    scene = make_scene(sphere(tessellation=8), point(position=(4.0, 3.0, 1.0)), width=64, height=48)
    raster, used = render_raster(scene, "minimal")
    assert used.shadow_lights == (0,)
    unshadowed, _ = render_raster(scene, without_shadow_rays(used))
    mitsuba = render_scene(scene, geometry="mesh", plan="minimal")
    assert mitsuba.plan.shadow_lights == (0,)
    mitsuba_unshadowed = render_scene(scene, geometry="mesh", plan=without_shadow_rays(mitsuba.plan))
    for kept, dropped in ((raster.rgb, unshadowed.rgb), (mitsuba.rgb, mitsuba_unshadowed.rgb)):
        assert (np.abs(dropped - kept).max(axis=-1) > 0.01).sum() >= 5


def test_default_render_is_the_full_plan(make_scene):
    scene = make_scene(floor(), sphere(center=(0.0, 1.5, 0.0)), point(), width=32, height=24)
    default, full = render_scene(scene), render_scene(scene, plan="full")
    assert default.plan == full.plan == full_plan(scene)
    np.testing.assert_array_equal(default.rgb, full.rgb)


def test_mono_flag_still_renders_mono_and_says_so(make_scene):
    require_llvm()  # the mono variants are JIT variants
    result = render_scene(make_scene(sphere(), point(), width=16, height=12), mono=True)
    assert result.plan.mono and result.plan.reasons[-1] == f"mono: rendered in {result.variant} (requested)"
    assert result.aovs["diffuse"].shape == result.rgb.shape  # the one channel repeated, like the image


def test_an_explicit_rgb_variant_overrides_a_mono_plan_and_says_so(make_scene):
    scene = make_scene(sphere(), point(), width=16, height=12)
    result = render_scene(scene, plan="minimal", variant="scalar_rgb")
    assert not result.plan.mono
    assert result.plan.reasons[-1] == "rgb: rendered in scalar_rgb (requested)"


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"mode": "path", "spp": 4, "plan": "minimal"}, "plan: plans are derived for the local model"),
    ({"mono": True, "plan": "minimal"}, "mono: the plan chooses the colour flavour"),
    ({"geometry": "mesh", "plan": "from-analytic"}, "plan: derived for geometry 'analytic'"),
])
def test_render_rejects_conflicting_plan_arguments(make_scene, kwargs, message):
    scene = make_scene(sphere(), width=8, height=6)
    if kwargs.get("plan") == "from-analytic":
        kwargs = dict(kwargs, plan=derive_plan(scene))
    with pytest.raises(ValueError, match=message):
        render_scene(scene, **kwargs)


def test_raster_render_names_a_bad_ssaa(make_scene):
    with pytest.raises(ValueError, match="ssaa: must be an integer >= 1"):
        rasterize(make_scene(sphere(), width=8, height=6), ssaa=0, plan="minimal")
