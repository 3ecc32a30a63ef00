"""Inputs without a meaningful answer are clear errors that name the object, never NaN pixels."""

from __future__ import annotations

import numpy as np
import pytest
from environment_support import require_llvm

from harness.errors import SceneError
from harness.raster import inputs
from harness.scene import load_scene, loads
from harness.scene import model as m
from harness.stability.cases import PLANE, directional, point, scene_text, spot, table


@pytest.mark.parametrize(("body", "key", "fragment"), [
    (PLANE + point((float("nan"), 0.0, 1.0)), "lights[0].position", "must be finite"),
    (PLANE + point((0.0, 0.0, 1.0), float("inf")), "lights[0].intensity", "must be finite"),
    (PLANE + point((0.0, 0.0, 1.0), 1e39), "lights[0].intensity", "float32 range"),
    (PLANE + point((0.0, 0.0, 1e39)), "lights[0].position", "float32 range"),
    (PLANE + point((0.0, 0.0, 1.0), 1.0, (0.0, 0.0, 0.0)), "lights[0].attenuation", "identically 0"),
    (PLANE + directional((0.0, 0.0, 0.0)), "lights[0].direction", "zero vector"),
    (PLANE + spot((0.0, 0.0, 1.0), (0.0, 0.0, 0.0), 30.0), "lights[0].direction", "zero vector"),
    (table("objects", shape="sphere", material="m", radius=0.0), "objects[0].radius", "must be > 0"),
])
def test_a_scene_number_without_meaning_is_an_error_naming_its_key(body, key, fragment):
    with pytest.raises(SceneError) as info:
        loads(scene_text(body), "bad.toml")
    assert str(info.value).startswith(f"bad.toml: {key}: "), str(info.value)
    assert fragment in str(info.value)


@pytest.mark.parametrize(("obj", "fragment"), [
    ("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", "bad.obj:2: v: must be finite, got nan"),
    ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 1\nvn 0 0 0\nvn 0 0 1\nf 1//1 2//2 3//3\n", "vertex normal 1 is zero"),
    ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "every triangle is degenerate"),
])
def test_a_mesh_without_meaning_is_an_error_naming_its_file_and_object(tmp_path, obj, fragment):
    (tmp_path / "bad.obj").write_text(obj)
    scene = tmp_path / "scene.toml"
    scene.write_text(scene_text(table("objects", shape="mesh", material="m", file="bad.obj") + point((0, 0, 1))))
    with pytest.raises(SceneError) as info:
        load_scene(scene).objects[0].triangulate()
    assert fragment in str(info.value) and "objects[0].file" in str(info.value) and "bad.obj" in str(info.value)


def test_a_zero_light_direction_in_a_scene_built_in_code_is_an_error_naming_the_light():
    """The loader is bypassed; the rasterizer and Mitsuba's plugin still refuse, instead of shading NaN."""
    scene = loads(scene_text(PLANE + point((0.0, 0.0, 1.0))))
    bad = m.DirectionalLight(intensity=(1.0,) * 3, shadows=False, direction=(0.0, 0.0, 0.0))
    with pytest.raises(ValueError, match=r"lights\[1\]\.direction: must be a non-zero finite vector"):
        inputs.pack_lights(scene.lights + (bad,), np.float32)


def test_mitsuba_refuses_a_zero_light_direction_naming_the_plugin_and_node():
    from harness.mitsuba.variant import select_variant

    require_llvm()
    select_variant("llvm_ad_rgb")
    from harness.plugins.loading import load_dict

    with pytest.raises(ValueError, match=r"directional_light: parameter 'direction' must be a non-zero.*'light'"):
        load_dict({"type": "scene", "light": {"type": "directional_light", "direction": [0.0, 0.0, 0.0]}})
