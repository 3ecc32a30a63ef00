"""The scene format: every canonical scene loads; every mistake names file, key and fix."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.errors import SceneError
from harness.scene import DirectionalLight, PointLight, SpotLight, load_scene, loads

MINIMAL = """
[camera]
origin = [0, 0, 5]
target = [0, 0, 0]
fov = 40
width = 32
height = 24
[materials.m]
kd = 0.5
[[objects]]
shape = "sphere"
material = "m"
radius = 1
"""


def test_every_scene_file_in_scenes_loads(scenes_dir):
    files = sorted(scenes_dir.glob("*.toml"))
    assert len(files) >= 9
    for f in files:
        scene = load_scene(f)
        assert scene.objects and scene.camera.width > 0


def test_defaults_are_those_documented():
    scene = loads(MINIMAL)
    cam = scene.camera
    assert (cam.up, cam.near, cam.far) == ((0.0, 1.0, 0.0), 1e-2, 1e4)
    mat = scene.materials["m"]
    assert (mat.ka, mat.ks, mat.n, mat.model) == ((0.0,) * 3, (0.0,) * 3, 10.0, "phong")
    assert scene.ambient == (0.0, 0.0, 0.0)
    assert scene.objects[0].tessellation == 32 and scene.objects[0].smooth


def test_specular_model_is_read_and_only_a_non_default_model_changes_the_content_hash():
    """Scenes written before the ``model`` key existed are Phong scenes: their hash (and references) stay."""
    default = loads(MINIMAL)
    phong = loads(MINIMAL.replace("kd = 0.5", 'kd = 0.5\nmodel = "phong"'))
    blinn = loads(MINIMAL.replace("kd = 0.5", 'kd = 0.5\nmodel = "blinn-phong"'))
    assert blinn.materials["m"].model == "blinn-phong"
    assert default.content_hash() == phong.content_hash() != blinn.content_hash()


def test_scalar_colour_means_grey():
    assert loads(MINIMAL).materials["m"].kd == (0.5, 0.5, 0.5)


def test_lights_of_each_type_parse_with_their_parameters():
    scene = loads(MINIMAL + """
[[lights]]
type = "point"
position = [1, 2, 3]
intensity = [1, 2, 3]
[[lights]]
type = "spot"
position = [0, 3, 0]
direction = [0, -1, 0]
cutoff = 30
exponent = 2
intensity = 5
attenuation = [0, 0, 1]
shadows = true
[[lights]]
type = "directional"
direction = [1, -1, 0]
intensity = 0.5
""")
    point, spot, sun = scene.lights
    assert isinstance(point, PointLight) and point.attenuation == (1.0, 0.0, 0.0) and not point.shadows
    assert isinstance(spot, SpotLight) and spot.cutoff == 30 and spot.exponent == 2 and spot.shadows
    assert isinstance(sun, DirectionalLight) and sun.intensity == (0.5,) * 3


@pytest.mark.parametrize(
    ("edit", "key", "fragment"),
    [
        (("n = 10", "n = -3"), "materials.m.n", "must be >= 0, got -3"),
        (("kd = 0.5", "kd = 0.5\ncolour = 1"), "materials.m.colour", "unknown key"),
        (("radius = 1", "radius = 0"), "objects[0].radius", "must be > 0"),
        (("radius = 1", 'radius = "big"'), "objects[0].radius", "must be a number"),
        (("radius = 1", "radius = nan"), "objects[0].radius", "must be finite"),
        (("fov = 40", "fov = 180"), "camera.fov", "must be < 180"),
        (("width = 32", "width = 32.5"), "camera.width", "must be an integer"),
        (('shape = "sphere"', 'shape = "cube"'), "objects[0].shape", "must be one of"),
        (('material = "m"', 'material = "gold"'), "objects[0].material", "unknown material 'gold'"),
        (("target = [0, 0, 0]", "target = [0, 0, 5]"), "camera.target", "must differ from camera.origin"),
        (("target = [0, 0, 0]", "target = [0, 0, 0]\nup = [0, 0, 1]"), "camera.up", "parallel"),
        (("origin = [0, 0, 5]", "origin = [0, 5]"), "camera.origin", "array of 3 numbers"),
        (("kd = 0.5", "kd = [0.5, -0.1, 0.2]"), "materials.m.kd", "components must be >= 0"),
        (("radius = 1", "radius = 1\ntessellation = 2"), "objects[0].tessellation", "must be >= 3"),
        (("radius = 1", "radius = 1\nsmooth = 1"), "objects[0].smooth", "true or false"),
        (("n = 10", 'n = 10\nmodel = "blinn"'), "materials.m.model", "must be one of 'phong', 'blinn-phong'"),
    ],
)
def test_invalid_values_name_file_key_and_rule(write_scene, edit, key, fragment):
    text = MINIMAL.replace("[materials.m]\nkd = 0.5", "[materials.m]\nkd = 0.5\nn = 10")
    assert edit[0] in text
    path = write_scene(text.replace(edit[0], edit[1], 1))
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert message.startswith(f"{path}: {key}: "), message
    assert fragment in message
    assert "\n" not in message


@pytest.mark.parametrize(
    ("extra", "key", "fragment"),
    [
        ('[[lights]]\ntype = "point"\nposition = [0, 1, 0]\nintensity = 1\nattenuation = [0, 0, 0]',
         "lights[0].attenuation", "identically 0"),
        ('[[lights]]\ntype = "spot"\nposition = [0, 1, 0]\nintensity = 1\ndirection = [0, 0, 0]\ncutoff = 20',
         "lights[0].direction", "zero vector"),
        ('[[lights]]\ntype = "spot"\nposition = [0, 1, 0]\nintensity = 1\ndirection = [0, -1, 0]\ncutoff = 200',
         "lights[0].cutoff", "must be <= 180"),
        ('[[lights]]\ntype = "directional"\nintensity = 1', "lights[0].direction", "missing required key"),
        ('[[lights]]\ntype = "area"\nintensity = 1', "lights[0].type", "must be one of"),
        ('[[lights]]\ntype = "point"\nposition = [0, 1, 0]\nintensity = -1', "lights[0].intensity", ">= 0"),
        ('[[objects]]\nshape = "mesh"\nmaterial = "m"\nfile = "nowhere.obj"', "objects[1].file", "not found"),
        ('[[objects]]\nshape = "cylinder"\nmaterial = "m"\nradius = 1\np0 = [0, 0, 0]\np1 = [0, 0, 0]',
         "objects[1].p1", "must differ from p0"),
        ('[[objects]]\nshape = "sphere"\nmaterial = "m"\nradius = 1\nname = "sphere0"', "objects[1].name",
         "duplicate"),
        ("[fog]\ndensity = 1", "fog", "unknown key"),
    ],
)
def test_invalid_lights_and_objects_are_rejected(write_scene, extra, key, fragment):
    path = write_scene(MINIMAL + extra)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    assert str(info.value).startswith(f"{path}: {key}: "), str(info.value)
    assert fragment in str(info.value)


def test_unused_tessellation_on_mesh_is_an_error(write_scene, tmp_path):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path = write_scene(MINIMAL + '[[objects]]\nshape = "mesh"\nmaterial = "m"\nfile = "tri.obj"\ntessellation = 4')
    with pytest.raises(SceneError, match=r"objects\[1\]\.tessellation: not used by shape 'mesh'"):
        load_scene(path)


def test_invalid_toml_is_reported_with_the_file_name(write_scene):
    path = write_scene("[camera\n")
    with pytest.raises(SceneError, match="not valid TOML"):
        load_scene(path)


def test_missing_file_is_a_scene_error(tmp_path):
    with pytest.raises(SceneError, match="cannot read scene file"):
        load_scene(tmp_path / "absent.toml")


def test_camera_to_world_follows_mitsuba_look_at():
    cam = loads(MINIMAL).camera
    m = cam.to_world()
    np.testing.assert_allclose(m[:3, 2], [0, 0, -1])  # forward: towards the target
    np.testing.assert_allclose(m[:3, 1], [0, 1, 0])  # up
    np.testing.assert_allclose(m[:3, 0], [-1, 0, 0])  # +x is the image's left, as in Mitsuba
    np.testing.assert_allclose(m[:3, 3], [0, 0, 5])


def test_content_hash_changes_with_any_parameter_and_not_with_comments():
    base = loads(MINIMAL).content_hash()
    assert loads("# a comment\n" + MINIMAL).content_hash() == base
    assert loads(MINIMAL.replace("radius = 1", "radius = 1.0001")).content_hash() != base
    assert loads(MINIMAL.replace("kd = 0.5", "kd = 0.51")).content_hash() != base


def test_transform_scales_rotates_then_translates():
    from harness.scene import Transform

    t = Transform(translate=(1.0, 2.0, 3.0), rotate=(0.0, 90.0, 0.0), scale=(2.0, 2.0, 2.0)).matrix()
    p = t @ np.array([1.0, 0.0, 0.0, 1.0])
    np.testing.assert_allclose(p[:3], [1.0, 2.0, 3.0 - 2.0], atol=1e-12)  # x -> -z under +90° about y
    assert math.isclose(np.linalg.det(t[:3, :3]), 8.0)
