"""``harness export``: meshes that read back exactly, the seed's terms, and camera matrices that frame the
image exactly as the rasterizer and Mitsuba do."""

from __future__ import annotations

import json
import math
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from validate_support import EXAMPLES, SIZE

from harness.cli import main
from harness.export import export_scene, pixel_centre_ndc
from harness.raster import projection
from harness.registry import specular_models
from harness.scene import model as m
from harness.scene.catalog import resolve_scene, with_size

#: Mitsuba computes in float32: a pixel position of order 10² px carries a rounding error of order 1e-5 px.
MITSUBA_PIXEL_TOLERANCE = 1e-4
#: float32 unit directions agree to a few ulps (6e-8 each).
MITSUBA_DIRECTION_TOLERANCE = 1e-6


def exported(name: str, tmp_path, size=SIZE) -> tuple[m.Scene, dict]:
    scene = with_size(resolve_scene(name), size)
    return scene, json.loads(export_scene(scene, tmp_path / name).read_text())


def project(record: dict, p_world: np.ndarray) -> np.ndarray:
    """Pixel coordinates from the exported matrices and pixel-centre rule alone, as another renderer would."""
    view, proj = np.array(record["camera"]["view"]), np.array(record["camera"]["projection"])
    clip = np.concatenate([p_world, np.ones((len(p_world), 1))], axis=1) @ (proj @ view).T
    ndc = clip[:, :3] / clip[:, 3:]
    width, height = record["image"]["width"], record["image"]["height"]
    # Inverse of the rule "pixel (i, j) has its centre at ndc = (2(i + ½)/W − 1, 1 − 2(j + ½)/H)".
    return np.stack([width / 2 * (ndc[:, 0] + 1), height / 2 * (1 - ndc[:, 1])], axis=1)


def test_view_matrix_puts_the_eye_at_the_origin_looking_down_negative_z(tmp_path):
    scene, record = exported("teapot", tmp_path)
    view = np.array(record["camera"]["view"])
    eye, target = np.array(scene.camera.origin), np.array(scene.camera.target)
    np.testing.assert_allclose(view @ [*eye, 1], [0, 0, 0, 1], atol=1e-12)
    np.testing.assert_allclose(view @ [*target, 1], [0, 0, -np.linalg.norm(target - eye), 1], atol=1e-12)
    np.testing.assert_allclose(view[:3, :3] @ view[:3, :3].T, np.eye(3), atol=1e-12)
    assert np.linalg.det(view[:3, :3]) == pytest.approx(1.0)  # a rotation: right-handed stays right-handed
    up_in_eye = view[:3, :3] @ np.array(scene.camera.up)
    assert up_in_eye[0] == pytest.approx(0.0, abs=1e-12) and up_in_eye[1] > 0


def test_projection_sends_near_to_minus_one_and_far_to_plus_one(tmp_path):
    scene, record = exported("teapot", tmp_path)
    proj = np.array(record["camera"]["projection"])
    for distance, ndc_z in ((scene.camera.near, -1.0), (scene.camera.far, 1.0)):
        clip = proj @ [0.0, 0.0, -distance, 1.0]
        assert clip[2] / clip[3] == pytest.approx(ndc_z, abs=1e-9)
    assert record["camera"]["fov_y_deg"] == pytest.approx(
        math.degrees(2 * math.atan(math.tan(math.radians(scene.camera.fov) / 2) * SIZE[1] / SIZE[0])))


@pytest.mark.parametrize("name", ["teapot", "example", "spot_floor"])
def test_exported_matrices_place_vertices_where_the_rasterizer_does(tmp_path, name):
    scene, record = exported(name, tmp_path)
    p_world = np.concatenate([obj.triangulate().p_world for obj in scene.objects])
    proj = projection(scene.camera)
    ahead = proj.depth(p_world) > scene.camera.near
    expected = proj.world_to_screen(p_world[ahead])
    np.testing.assert_allclose(project(record, p_world[ahead]), expected, atol=1e-9)


@pytest.fixture(scope="module")
def mitsuba():
    from harness.mitsuba.variant import select_variant

    select_variant("auto")
    import mitsuba as mi

    return mi


def _sensor(mi, camera):
    from harness.mitsuba.scene import sensor_dict

    return mi.load_dict(sensor_dict(camera))


@pytest.mark.parametrize("name", ["teapot", "example"])
def test_exported_matrices_place_vertices_where_mitsuba_does(tmp_path, mitsuba, name):
    import drjit as dr

    mi = mitsuba
    scene, record = exported(name, tmp_path)
    p_world = np.concatenate([obj.triangulate().p_world for obj in scene.objects])
    # Mitsuba's sensor projects a world point to its film position (in pixels) in sample_direction.
    interaction = dr.zeros(mi.Interaction3f, len(p_world))
    interaction.p = mi.Point3f(*(p_world[:, k].astype(np.float32) for k in range(3)))
    sample, _ = _sensor(mi, scene.camera).sample_direction(interaction, mi.Point2f(0.0), True)
    on_film = np.array(sample.pdf) > 0
    assert on_film.mean() > 0.5
    film_position = np.stack([np.array(sample.uv.x), np.array(sample.uv.y)], axis=1)
    np.testing.assert_allclose(project(record, p_world)[on_film], film_position[on_film],
                               atol=MITSUBA_PIXEL_TOLERANCE)


def test_pixel_centre_rays_are_mitsubas_camera_rays(tmp_path, mitsuba):
    mi = mitsuba
    scene, record = exported("teapot", tmp_path)
    width, height = SIZE
    j, i = np.meshgrid(np.arange(height), np.arange(width), indexing="ij")
    ndc_x, ndc_y = pixel_centre_ndc(i.ravel(), j.ravel(), width, height)
    # The exported rule: eye-space direction (ndc_x·tan(fov_x/2), ndc_y·tan(fov_x/2)/aspect, −1).
    tan_x = math.tan(math.radians(record["camera"]["fov_x_deg"]) / 2)
    tan_y = tan_x / record["camera"]["aspect"]
    d_eye = np.stack([ndc_x * tan_x, ndc_y * tan_y, -np.ones_like(ndc_x)], axis=1)
    d_world = d_eye @ np.linalg.inv(np.array(record["camera"]["view"]))[:3, :3].T
    d_world /= np.linalg.norm(d_world, axis=1, keepdims=True)
    u, v = (i.ravel() + 0.5) / width, (j.ravel() + 0.5) / height
    film = mi.Point2f(u.astype(np.float32), v.astype(np.float32))
    rays, _ = _sensor(mi, scene.camera).sample_ray(0.0, 0.0, film, mi.Point2f(0.5))
    mitsuba_d = np.stack([np.array(rays.d.x), np.array(rays.d.y), np.array(rays.d.z)], axis=1)
    np.testing.assert_allclose(d_world, mitsuba_d, atol=MITSUBA_DIRECTION_TOLERANCE)


def read_obj(path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions, normals and 0-based faces of an OBJ file whose faces are ``f a//a b//b c//c``."""
    rows = {"v": [], "vn": [], "f": []}
    for line in path.read_text().splitlines():
        key, *values = line.split() or [""]
        if key in ("v", "vn"):
            rows[key].append([float(x) for x in values])
        elif key == "f":
            corners = [tuple(int(i) for i in value.split("//")) for value in values]
            assert all(v == n for v, n in corners)  # one normal per vertex, same index
            rows[key].append([v - 1 for v, _ in corners])
    return np.array(rows["v"]), np.array(rows["vn"]), np.array(rows["f"])


def test_meshes_read_back_exactly_from_obj_ply_and_json(tmp_path):
    import trimesh

    scene, record = exported("example", tmp_path)
    folder = tmp_path / "example"
    for obj, entry in zip(scene.objects, record["objects"], strict=True):
        mesh = obj.triangulate()
        expected = (mesh.p_world, mesh.n_world, mesh.faces)
        ply = trimesh.load(folder / entry["files"]["ply"], process=False, maintain_order=True)
        data = json.loads((folder / entry["files"]["json"]).read_text())
        for read in (read_obj(folder / entry["files"]["obj"]), (ply.vertices, ply.vertex_normals, ply.faces),
                     (data["positions"], data["normals"], data["triangles"])):
            for got, want in zip(read, expected, strict=True):
                np.testing.assert_array_equal(got, want)
        assert entry["id"] == obj.index + 1 and entry["material"] == obj.material


def test_specular_model_is_exported_in_words_and_formula(tmp_path):
    scene, record = exported("blinn_sphere", tmp_path)
    assert {m["model"] for m in record["materials"].values()} == {"blinn-phong"}
    assert set(record["shading"]["specular"]) == set(specular_models())
    assert "H = unit(L + V)" in record["shading"]["specular"]["blinn-phong"]
    assert "R = 2(N.L)N - L" in record["shading"]["specular"]["phong"]


def test_materials_lights_and_ambient_are_in_the_seeds_terms(tmp_path):
    scene, record = exported("example", tmp_path)
    assert record["Ia"] == list(scene.ambient)
    for name, material in scene.materials.items():
        assert record["materials"][name] == {"ka": list(material.ka), "kd": list(material.kd),
                                             "ks": list(material.ks), "n": material.n, "model": "phong"}
    point, spot, directional = record["lights"]
    source_point, source_spot, source_directional = scene.lights
    assert point == {"type": "point", "Ip": list(source_point.intensity), "shadows": source_point.shadows,
                     "position": list(source_point.position), "attenuation": list(source_point.attenuation)}
    assert (spot["cutoff_deg"], spot["exponent"]) == (source_spot.cutoff, source_spot.exponent)
    axis = np.array(source_spot.direction)
    np.testing.assert_allclose(spot["direction"], axis / np.linalg.norm(axis), rtol=1e-15)
    travel = np.array(source_directional.direction)
    np.testing.assert_allclose(directional["direction"], travel / np.linalg.norm(travel), rtol=1e-15)
    assert "position" not in directional and "attenuation" not in directional


@pytest.mark.parametrize(("fmt", "written"),
                         [("obj", {"obj"}), ("ply", {"ply"}), ("all", {"obj", "ply", "json"})])
def test_export_cli_writes_the_chosen_mesh_format_and_size(tmp_path, capsys, fmt, written):
    out = tmp_path / "out"
    assert main(["export", "specular_sphere", "--format", fmt, "--out", str(out), "--size", "32x24"]) == 0
    record = json.loads((out / "scene.json").read_text())
    assert set(record["objects"][0]["files"]) == written
    assert {p.suffix[1:] for p in (out / "meshes").iterdir()} == written
    assert (record["image"]["width"], record["image"]["height"]) == (32, 24)


def test_scene_json_names_its_source_file_relative_to_its_folder_and_it_resolves_there(tmp_path, monkeypatch):
    import shutil

    from harness.export import source_file
    from harness.scene.catalog import scene_path

    scene = tmp_path / "scenes" / "sphere.toml"
    scene.parent.mkdir()
    shutil.copy(scene_path("specular_sphere"), scene)
    monkeypatch.chdir(tmp_path)  # the export is given relative paths; the record does not depend on them
    assert main(["export", "scenes/sphere.toml", "--format", "obj", "--out", "exports/sphere"]) == 0
    record = json.loads((tmp_path / "exports" / "sphere" / "scene.json").read_text())
    assert record["source"]["file"] == "../../scenes/sphere.toml"
    # The folder moves with the scenes: the path resolves against the folder of scene.json, not the cwd.
    shutil.copytree(tmp_path, tmp_path.parent / "moved")
    moved = tmp_path.parent / "moved"
    monkeypatch.chdir(moved / "exports")
    assert source_file(moved / "exports" / "sphere" / "scene.json").samefile(moved / "scenes" / "sphere.toml")
    assert source_file("sphere/scene.json") == Path("../scenes/sphere.toml")  # from the working directory


def test_source_file_of_an_older_export_naming_it_absolute_is_that_file(tmp_path):
    from harness.export import source_file
    from harness.scene.catalog import scene_path

    absolute = str(scene_path("teapot").resolve())
    (tmp_path / "scene.json").write_text(json.dumps({"source": {"file": absolute}}))
    assert str(source_file(tmp_path / "scene.json")) == absolute


@pytest.mark.parametrize(("args", "mentioned"), [(["no_such_scene"], "no_such_scene"),
                                                 (["teapot", "--size", "0x10"], "--size"),
                                                 (["teapot", "--format", "stl"], "--format")])
def test_export_cli_bad_input_exits_2(tmp_path, capsys, args, mentioned):
    assert main(["export", *args, "--out", str(tmp_path)]) == 2
    assert mentioned in capsys.readouterr().err


def test_readme_worked_example_prints_what_it_says(tmp_path):
    """The worked example of examples/README.md, run on a fresh export, prints exactly what it shows."""
    text = (EXAMPLES / "README.md").read_text()
    section = text[text.index("## Worked example"):]
    code = re.search(r"```python\n(.*?)```", section, re.S)[1]
    shown = re.search(r"```text\n(.*?)```", section, re.S)[1]
    export_dir = re.search(r"harness export specular_sphere --out ([\w.-]+)", section)[1]
    assert main(["export", "specular_sphere", "--out", str(tmp_path / export_dir)]) == 0
    printed = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True,
                             check=True)
    assert printed.stdout == shown
