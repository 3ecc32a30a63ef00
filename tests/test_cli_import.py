"""``harness import``: a model file in, a scene out that renders it at once, in both backends, and validates."""

from __future__ import annotations

import json
import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from wavefront_models import write_sphere_obj

from harness.cli import main
from harness.errors import HarnessWarning
from harness.scene import load_scene

ROOT = Path(__file__).resolve().parent.parent
NUMPY_RENDERER = f"{{python}} {ROOT / 'examples' / 'numpy_renderer.py'} {{scene}} {{out}} --shading {{shading}}"


def _import(capsys, *argv) -> dict:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HarnessWarning)
        code = main(["import", *map(str, argv), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    return json.loads(out)


def test_import_copies_the_mtl_materials_and_maps_them_per_usemtl(tmp_path, capsys):
    (tmp_path / "models").mkdir()
    obj = write_sphere_obj(tmp_path / "models", normals=False)
    summary = _import(capsys, obj, "--out", tmp_path / "scenes" / "sphere.toml", "--fill")
    assert summary["objects"] == ["mesh0/red", "mesh0/blue"] and summary["materials"] == ["blue", "red"]
    assert summary["lights"] == 2 and summary["size"] == [320, 240]
    text = (tmp_path / "scenes" / "sphere.toml").read_text()
    assert 'file = "../models/sphere.obj"' in text  # relative to the scene file
    scene = load_scene(tmp_path / "scenes" / "sphere.toml")  # reads no MTL: the materials are the TOML's
    red = scene.materials["red"]
    assert (red.ka, red.kd, red.ks, red.n) == ((0.2, 0.05, 0.05), (0.7, 0.1, 0.1), (0.5,) * 3, 40.0)
    # Editing the TOML changes the material the mesh is rendered with.
    edited = tmp_path / "scenes" / "edited.toml"
    edited.write_text(text.replace("kd = [0.7, 0.1, 0.1]", "kd = [0, 1, 0]"))
    assert load_scene(edited).material_of(load_scene(edited).objects[0]).kd == (0.0, 1.0, 0.0)


@pytest.mark.parametrize(("fov", "size", "view"), [(40.0, "320x240", "-0.35 -0.35 -1"), (90.0, "100x300", "0 -1 0"),
                                                   (20.0, "400x100", "1 0 0")])
def test_the_camera_frames_the_models_bounding_sphere(tmp_path, capsys, fov, size, view):
    from harness.raster.camera import projection

    obj = write_sphere_obj(tmp_path, normals=True)
    _import(capsys, obj, "--out", tmp_path / "s.toml", "--fov", fov, "--size", size, "--view", *view.split())
    scene = load_scene(tmp_path / "s.toml")
    width, height = scene.camera.width, scene.camera.height
    assert f"{width}x{height}" == size and scene.camera.fov == fov
    forward = np.subtract(scene.camera.target, scene.camera.origin)
    np.testing.assert_allclose(forward / np.linalg.norm(forward), np.array(view.split(), float) /
                               np.linalg.norm(np.array(view.split(), float)), atol=1e-5)
    # Every vertex lands inside the image, and the sphere fills most of its narrower side.
    points = np.concatenate([o.triangulate().p_world for o in scene.objects])
    pixels = projection(scene.camera).world_to_screen(points)
    assert (pixels[:, 0] > 0).all() and (pixels[:, 0] < width).all()
    assert (pixels[:, 1] > 0).all() and (pixels[:, 1] < height).all()
    extent = np.ptp(pixels, axis=0) / [width, height]
    assert extent.max() > 0.7
    assert scene.camera.near < np.linalg.norm(scene.camera.origin) - 1 < scene.camera.far


def test_an_imported_model_renders_in_both_backends_alike(tmp_path, capsys):
    obj = write_sphere_obj(tmp_path, normals=False)
    _import(capsys, obj, "--out", tmp_path / "s.toml", "--size", "48x36")
    from harness.imageio import aov, read_exr, rgb

    assert main(["render", str(tmp_path / "s.toml"), "--backend", "raster", "--interp", "perspective",
                 "--out", str(tmp_path / "r.exr")]) == 0
    assert main(["render", str(tmp_path / "s.toml"), "--geometry", "mesh", "--out", str(tmp_path / "m.exr")]) == 0
    ours, ref = read_exr(tmp_path / "r.exr"), read_exr(tmp_path / "m.exr")
    ids = np.rint(aov(ref, "object_id")).reshape(36, 48)
    covered = (aov(ours, "object_id").reshape(36, 48) > 0) & (ids > 0)
    assert covered.mean() > 0.3 and set(np.unique(ids)) == {0, 1, 2}
    # The pixel-by-pixel comparison under the error model is tests/raster/test_mitsuba_reference.py's; here the
    # command line's two images are the same picture.
    assert np.median(np.abs(rgb(ours) - rgb(ref))[covered]) < 1e-5


def test_validate_runs_on_an_imported_scene(tmp_path, capsys):
    obj = write_sphere_obj(tmp_path, normals=True)
    _import(capsys, obj, "--out", tmp_path / "s.toml", "--size", "32x24")
    code = main(["validate", "--cmd", NUMPY_RENDERER, "--scenes", str(tmp_path / "s.toml"), "--output-format", "npy",
                 "--out", str(tmp_path / "validate"), "--cache", str(tmp_path / "cache"), "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    cases = json.loads(out)["cases"]
    assert len(cases) == 3 and all(case["passed"] for case in cases)


def test_a_gltf_model_gets_one_material_to_edit_and_the_reason(tmp_path, capsys):
    import trimesh

    trimesh.creation.icosphere(subdivisions=2).export(tmp_path / "ball.glb")
    summary = _import(capsys, tmp_path / "ball.glb", "--out", tmp_path / "ball.toml")
    assert summary["materials"] == ["default"]
    assert "metallic-roughness, which has no Phong equivalent" in (tmp_path / "ball.toml").read_text()


def test_a_plain_obj_without_usemtl_gets_one_grey_material_and_one_warning_line(tmp_path, capsys):
    import trimesh

    trimesh.creation.icosphere(subdivisions=2).export(tmp_path / "ball.obj")  # no mtllib, no usemtl
    assert "usemtl" not in (tmp_path / "ball.obj").read_text()
    assert main(["import", str(tmp_path / "ball.obj"), "--out", str(tmp_path / "ball.toml")]) == 0
    err = capsys.readouterr().err
    assert err == ("harness: warning: ball.obj: no usemtl, so no materials: it gets one grey material to edit in "
                   "the scene\n")
    scene = load_scene(tmp_path / "ball.toml")
    assert list(scene.materials) == ["default"] and "the OBJ has no usemtl" in (tmp_path / "ball.toml").read_text()
    assert main(["render", str(tmp_path / "ball.toml"), "--backend", "raster", "--size", "32x24", "--out",
                 str(tmp_path / "ball.exr")]) == 0
    from harness.imageio import read_image

    assert read_image(tmp_path / "ball.exr")[0].max() > 0  # the grey ball is lit


def test_a_tiny_view_vector_is_a_direction_like_any_other(tmp_path, capsys):
    """(1e-300, 1e-300, 1e-300) points where (1, 1, 1) does: its norm underflowed, the camera went to infinity."""
    obj = write_sphere_obj(tmp_path, normals=False)
    scenes = {}
    for name, view in (("tiny", "1e-300"), ("unit", "1")):
        _import(capsys, obj, "--out", tmp_path / f"{name}.toml", "--view", view, view, view)
        scenes[name] = load_scene(tmp_path / f"{name}.toml")
    np.testing.assert_allclose(scenes["tiny"].camera.origin, scenes["unit"].camera.origin, rtol=1e-12)


def test_unsupported_mtl_statements_are_warned_on_stderr_once_each(tmp_path, capsys):
    obj = write_sphere_obj(tmp_path, normals=False)
    assert main(["import", str(obj), "--out", str(tmp_path / "s.toml")]) == 0
    err = capsys.readouterr().err
    assert err == f"harness: warning: {tmp_path / 'sphere.mtl'}:8: map_Kd: a texture map is not supported; ignored\n"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["{obj}", "--view", "1", "x", "2"], "--view: expected a number, got 'x'"),
        (["{obj}", "--view", "0", "0", "0"], "--view: must be three finite numbers, not all 0, got [0.0, 0.0, 0.0]"),
        (["{obj}", "--fov", "180"], "--fov: must be > 0 and < 180 degrees, got 180"),
        (["{obj}", "--fov", "0"], "--fov: must be > 0, got 0"),
        (["{obj}", "--size", "10by10"], "--size: expected WIDTHxHEIGHT"),
        (["{tmp}/nowhere.obj"], "{tmp}/nowhere.obj: no such model file"),
        (["{obj}", "--out", "{tmp}/s.json"], "--out: must end in .toml, got {tmp}/s.json"),
        (["{broken}"], "{tmp}/broken.obj:2: mtllib: missing.mtl not found"),
    ],
)
def test_bad_input_is_one_line_exit_2_and_writes_nothing(tmp_path, capsys, argv, message):
    obj = write_sphere_obj(tmp_path, normals=False)
    (tmp_path / "broken.obj").write_text("v 0 0 0\nmtllib missing.mtl\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n")
    fill = {"obj": str(obj), "tmp": str(tmp_path), "broken": str(tmp_path / "broken.obj")}
    argv = [a.format(**fill) for a in argv]
    if "--out" not in argv:
        argv += ["--out", str(tmp_path / "s.toml")]
    assert main(["import", *argv]) == 2
    err = capsys.readouterr().err.splitlines()
    errors = [line for line in err if not line.startswith("harness: warning:")]
    assert len(errors) == 1 and message.format(**fill) in errors[0], err
    assert not (tmp_path / "s.toml").exists() and not (tmp_path / "s.json").exists()


def test_fov_is_along_the_width(tmp_path, capsys):
    obj = write_sphere_obj(tmp_path, normals=False)
    _import(capsys, obj, "--out", tmp_path / "s.toml", "--size", "400x100", "--fov", "60")
    camera = load_scene(tmp_path / "s.toml").camera
    # A wide image: the narrow (vertical) field decides the distance, from the horizontal fov and the aspect.
    half_vertical = math.atan(math.tan(math.radians(30)) * 100 / 400)
    distance = np.linalg.norm(np.subtract(camera.origin, camera.target))
    radius = 1.0  # the unit sphere's bounding sphere
    # The silhouette (tan of its half-angle r / sqrt(d² - r²)) spans 1/1.1 of the narrow half-side on the image
    # plane: d = r·sqrt(1 + (1.1 / tan(half_vertical))²).
    assert distance == pytest.approx(radius * math.sqrt(1 + (1.1 / math.tan(half_vertical))**2), rel=1e-5)


@pytest.mark.parametrize("argv", [
    ["plan", "{scene}"], ["export", "{scene}", "--out", "{tmp}/export"],
    ["artefacts", "{scene}", "--out", "{tmp}/artefacts", "--no-study"],
    ["sweep", "{scene}", "--out", "{tmp}/sweep", "--repeats", "1", "--budget", "rmse=1e30"],
    ["refs", "build", "{scene}", "--out", "{tmp}/refs"],
    ["render", "{scene}", "--backend", "raster", "--shading", "flat", "--out", "{tmp}/flat.exr"],
], ids=lambda argv: argv[0])
def test_every_scene_verb_runs_on_a_scene_whose_materials_come_from_an_mtl(tmp_path, capsys, argv):
    from wavefront_models import write_sphere_scene

    scene = write_sphere_scene(tmp_path, normals=False)
    scene.write_text(scene.read_text().replace("width = 64", "width = 16").replace("height = 48", "height = 12"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HarnessWarning)
        code = main([a.format(scene=scene, tmp=tmp_path) for a in argv])
    err = capsys.readouterr().err
    assert code == 0 and "Traceback" not in err, err


def _scaled_obj(folder: Path, scale: float) -> Path:
    """:func:`write_sphere_obj`'s sphere (its MTL too), every coordinate times ``scale``."""
    folder.mkdir(parents=True, exist_ok=True)
    obj = write_sphere_obj(folder, normals=False)
    lines = [" ".join(["v", *(f"{float(x) * scale:.17g}" for x in line.split()[1:])]) if line.startswith("v ")
             else line for line in obj.read_text().splitlines()]
    obj.write_text("\n".join(lines) + "\n")
    return obj


def _render_both(capsys, scene: Path, folder: Path) -> dict:
    from harness.imageio import read_exr

    images = {}
    for backend in ("mitsuba", "raster"):
        extra = ["--geometry", "mesh"] if backend == "mitsuba" else ["--interp", "perspective"]
        code = main(["render", str(scene), "--backend", backend, *extra, "--out", str(folder / f"{backend}.exr")])
        assert code == 0, capsys.readouterr().err
        capsys.readouterr()
        images[backend] = read_exr(folder / f"{backend}.exr")
    return images


#: What changes between the sphere at scale 1 and at another: only the rounding of its coordinates (written
#: with 17 digits, so float64's 2^-53 of them) and the camera's (9 digits, 5e-10 of them), which the float32
#: renderers round again to 2^-24: each pixel's colour moves by a few float32 ulps of values <= 1, and a
#: pixel centre would have to lie within that of a silhouette to change coverage. 1e-5 is about 100 ulps.
SCALE_TOLERANCE = 1e-5


@pytest.mark.parametrize("scale", [1e15, 1e30, 1e-15, 1e-30])
def test_a_model_of_any_scale_renders_as_at_scale_1_in_both_backends(tmp_path, capsys, scale):
    """Mitsuba rendered these black (its intersections overflowed or underflowed in float32): both backends now
    render each in its power-of-two length unit, and give the picture of the unit sphere."""
    from harness.imageio import aov, rgb

    images = {}
    for name, factor in (("unit", 1.0), ("scaled", scale)):
        obj = _scaled_obj(tmp_path / name, factor)
        _import(capsys, obj, "--out", tmp_path / name / "s.toml", "--size", "24x18")
        images[name] = _render_both(capsys, tmp_path / name / "s.toml", tmp_path / name)
    for backend in ("mitsuba", "raster"):
        unit, scaled = images["unit"][backend], images["scaled"][backend]
        assert rgb(scaled).max() > 0.1  # lit, not black
        np.testing.assert_array_equal(aov(scaled, "object_id"), aov(unit, "object_id"))
        np.testing.assert_allclose(rgb(scaled), rgb(unit), atol=SCALE_TOLERANCE)
        np.testing.assert_allclose(aov(scaled, "position"), aov(unit, "position") * scale, rtol=1e-5,
                                   atol=1e-5 * scale)
    # ... so the backends agree at any scale exactly as they agree on the unit sphere.
    for key in ("mitsuba", "raster"):
        np.testing.assert_allclose(rgb(images["scaled"][key]) - rgb(images["scaled"]["raster"]),
                                   rgb(images["unit"][key]) - rgb(images["unit"]["raster"]), atol=2 * SCALE_TOLERANCE)


@pytest.mark.parametrize(("fov", "message"), [
    ("1e-6", "--fov: must be >= 0.00341 degrees at width 24, got 1e-06: narrower, float32 rounding of the "
             "camera's rays (2^-24 of their length) moves them by"),
    ("179.99", "--fov: 179.99 degrees frames the model from 8.19e-09 off its bounding sphere, less than 100 "
               "float32 roundings of the camera's coordinates"),
])
def test_a_fov_float32_cannot_frame_is_refused_in_one_line(tmp_path, capsys, fov, message):
    """Mitsuba rendered --fov 1e-6 black (every ray rounded to one direction); 179.99 was black in both (the
    model framed by its angle shrank to a dot): refused, naming the flag and the float32 reason."""
    obj = write_sphere_obj(tmp_path, normals=False)
    assert main(["import", str(obj), "--out", str(tmp_path / "s.toml"), "--size", "24x18", "--fov", fov]) == 2
    err = capsys.readouterr().err
    errors = [line for line in err.splitlines() if not line.startswith("harness: warning:")]  # the MTL's map_Kd
    assert "Traceback" not in err and len(errors) == 1 and message in errors[0], err
    assert not (tmp_path / "s.toml").exists()


@pytest.mark.parametrize("fov", ["0.1", "170"])
def test_the_narrowest_and_widest_fov_that_frame_render_the_model_in_both_backends(tmp_path, capsys, fov):
    from harness.imageio import aov, rgb

    obj = write_sphere_obj(tmp_path, normals=False)
    _import(capsys, obj, "--out", tmp_path / "s.toml", "--size", "24x18", "--fov", fov)
    images = _render_both(capsys, tmp_path / "s.toml", tmp_path)
    ids = {k: aov(v, "object_id") for k, v in images.items()}
    covered = (ids["mitsuba"] > 0) & (ids["raster"] > 0)
    assert covered.mean() > 0.05 and (ids["mitsuba"] > 0).sum() == pytest.approx((ids["raster"] > 0).sum(), abs=3)
    # Same bound as test_an_imported_model_renders_in_both_backends_alike: the same picture.
    difference = np.abs(rgb(images["mitsuba"]) - rgb(images["raster"])).max(-1).reshape(-1)
    assert np.median(difference[covered.reshape(-1)]) < 1e-5
