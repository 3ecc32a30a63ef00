"""``examples/moderngl_renderer.py``: a real OpenGL renderer (moderngl, EGL) against our rasterizer, per pixel.

Every canonical scene, with its shadows switched off (the OpenGL example has none), is exported at 64×48,
drawn by the example as a third party's command would be, and compared with ``harness.raster.render`` in the
same shading mode, pixel by pixel, away from silhouettes.

Tolerance: :data:`TOLERANCE` × max(1, |ours|). Both evaluate the model in float32 (ε = 6e-8), but the GPU
from float32 vertex data, with its own float32 plane equations for the varyings (ours: float64 barycentrics)
and its own exp/log; cosⁿ turns a relative error δ in cos α into n·δ (n up to 60 here), and at a pixel centre
that lies on a shared triangle edge the GPU's fixed-point vertex snapping moves the sample by up to 1/512 px.
Measured on Mesa llvmpipe: at most 4.9e-5 (Gouraud, such an edge pixel of ``spot_floor``), typically below
2e-6 — so 1e-4 (≈ 1700 ε) leaves room for another driver's rounding, and any real difference of the model
(a wrong exponent, attenuation, interpolation) is orders of magnitude larger.
"""

from __future__ import annotations

import dataclasses
import functools
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from environment_support import egl_missing, require

from harness.export import export_scene
from harness.raster import render
from harness.scene import model as m
from harness.scene.catalog import CANONICAL_SCENES, resolve_scene, with_size

ROOT = Path(__file__).resolve().parents[2]
RENDERER = ROOT / "examples" / "moderngl_renderer.py"
SIZE = (64, 48)
#: Relative per-pixel tolerance against our float32 rasterizer (the module docstring says why).
TOLERANCE = 1e-4
#: A depth second difference above this fraction of the depth marks an occlusion edge inside one object.
DEPTH_KINK = 0.01
#: Flat shading: at most this fraction of the compared pixels may take the neighbouring face's value (pixel
#: centres within rounding of an edge between two faces, which each rasterizer assigns its own way).
FLAT_TIES = 0.01


def without_shadows(scene: m.Scene) -> m.Scene:
    return dataclasses.replace(scene, lights=tuple(dataclasses.replace(light, shadows=False)
                                                   for light in scene.lights))


def canonical(name: str) -> m.Scene:
    return without_shadows(with_size(resolve_scene(name), SIZE))


def run_renderer(*args, env=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(RENDERER), *map(str, args)], capture_output=True, text=True,
                          timeout=120, env=env)


@functools.cache
def draw(scene_json: Path, shading: str, *options: str) -> np.ndarray:
    """The example's image of an exported scene (read-only; drawn once per scene file and options)."""
    out = scene_json.parent / f"{scene_json.stem}-gl-{shading}{''.join(options).replace('-', '_')}.npy"
    done = run_renderer(scene_json, out, "--shading", shading, *options)
    assert done.returncode == 0, done.stderr
    image = np.load(out)
    assert image.dtype == np.float32 and image.shape == (SIZE[1], SIZE[0], 3)
    image.flags.writeable = False
    return image


def _neighbours(a: np.ndarray) -> list[np.ndarray]:
    """The 3×3 neighbourhood of every pixel as 9 shifted copies (edge pixels repeated); index 4 is ``a``,
    index k and 8 − k are opposite neighbours."""
    h, w = a.shape[:2]
    padded = np.pad(a, [(1, 1), (1, 1)] + [(0, 0)] * (a.ndim - 2), mode="edge")
    return [padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1)]


def compared_pixels(ours) -> np.ndarray:
    """Covered pixels away from silhouettes in our render: the 3×3 neighbourhood is one object (coverage and
    objects eroded by 1 px) and no occlusion edge inside an object (a kink in depth) lies within 1 px."""
    object_id, depth = ours.aovs["object_id"], ours.aovs["depth"]
    one_object = np.all([other == object_id for other in _neighbours(object_id)], axis=0)
    around = _neighbours(depth)
    kink = np.any([np.abs(around[k] + around[8 - k] - 2 * depth) > DEPTH_KINK * depth for k in range(4)], axis=0)
    return (object_id > 0) & one_object & ~np.any(_neighbours(kink), axis=0)


def relative_error(image: np.ndarray, ours: np.ndarray) -> np.ndarray:
    return np.abs(image - ours).max(axis=-1) / np.maximum(1.0, np.abs(ours).max(axis=-1))


def assert_matches_ours(image: np.ndarray, ours, shading: str) -> float:
    """Per-pixel agreement within TOLERANCE on the compared pixels; returns the largest error there (flat:
    outside the tolerated ties)."""
    compared = compared_pixels(ours)
    assert compared.sum() > 0.3 * (ours.aovs["object_id"] > 0).sum()
    error = relative_error(image, ours.rgb)
    off = compared & ~(error <= TOLERANCE)  # NaN counts as off
    if shading == "flat" and off.any():
        # A tie takes the value of the face on the other side of an edge of ours: allowed only next to one.
        face_edge = np.any([relative_error(other, ours.rgb) > TOLERANCE for other in _neighbours(ours.rgb)], axis=0)
        assert not (off & ~face_edge).any(), f"flat values off away from face edges at {np.argwhere(off & ~face_edge)}"
        assert off.sum() <= FLAT_TIES * compared.sum(), f"{off.sum()} of {compared.sum()} pixels tie"
        compared = compared & ~off
    worst = float(error[compared].max())
    assert not off[compared].any(), f"max relative error {np.nanmax(error[compared]):.3g} > {TOLERANCE}"
    return worst


@pytest.fixture(scope="module")
def egl():
    require(egl_missing())


@pytest.fixture(scope="module")
def exports(tmp_path_factory):
    """``exports(name, scene)``: the scene exported once per module under ``name``; returns its scene.json."""
    root = tmp_path_factory.mktemp("moderngl")
    made: dict[str, Path] = {}

    def get(name: str, scene: m.Scene) -> Path:
        if name not in made:
            made[name] = export_scene(scene, root / name)
        return made[name]

    return get


@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_matches_our_rasterizer_per_pixel(egl, exports, name, shading):
    scene = canonical(name)
    image = draw(exports(name, scene), shading)
    ours = render(scene, shading=shading)  # Gouraud and Phong: screen-space interpolation, as the export says
    assert np.isfinite(image).all()
    assert ((image > 0).any(axis=-1) == (ours.aovs["object_id"] > 0)).mean() > 0.95  # same coverage
    assert_matches_ours(image, ours, shading)


@pytest.mark.parametrize("name", ["specular_sphere", "teapot"])
def test_blinn_phong_materials_and_the_specular_override(egl, exports, name):
    phong_scene, blinn_scene = canonical(name), canonical(name).with_specular_model("blinn-phong")
    phong_json, blinn_json = exports(name, phong_scene), exports(f"{name}-blinn", blinn_scene)
    assert all(mat["model"] == "blinn-phong" for mat in json.loads(blinn_json.read_text())["materials"].values())
    blinn = draw(blinn_json, "phong")
    assert_matches_ours(blinn, render(blinn_scene, shading="phong"), "phong")
    assert relative_error(blinn, draw(phong_json, "phong")).max() > 100 * TOLERANCE  # the models do differ
    np.testing.assert_array_equal(draw(phong_json, "phong", "--specular", "blinn-phong"), blinn)
    np.testing.assert_array_equal(draw(blinn_json, "phong", "--specular", "phong"), draw(phong_json, "phong"))


def test_a_material_without_model_is_phong(egl, exports, tmp_path):
    scene_json = exports("specular_sphere", canonical("specular_sphere"))
    record = json.loads(scene_json.read_text())
    for mat in record["materials"].values():
        mat.pop("model", None)
    stripped = scene_json.parent / "no-model.json"
    stripped.write_text(json.dumps(record))
    np.testing.assert_array_equal(draw(stripped, "phong"), draw(scene_json, "phong"))


def test_8bit_output_lies_on_the_k_over_255_grid_clipped_at_1(egl, exports):
    scene_json = exports("specular_sphere", canonical("specular_sphere"))
    linear = draw(scene_json, "phong")
    eight = draw(scene_json, "phong", "--8bit")
    assert linear.max() > 1.0  # the highlight exceeds 1: there is something to clip
    k = eight.astype(np.float64) * 255.0
    np.testing.assert_allclose(k, np.round(k), atol=1e-4)
    assert eight.min() >= 0.0 and eight.max() == 1.0
    assert (eight[linear > 1.0] == 1.0).all()
    assert np.abs(eight - np.clip(linear, 0.0, 1.0)).max() <= 1.0 / 255.0 + 1e-6  # llvmpipe: ≤ 0.5/255


@pytest.mark.parametrize("name", ["specular_sphere", "lowpoly_sphere"])
def test_break_gouraud_per_pixel_is_phong(egl, exports, name):
    scene_json = exports(name, canonical(name))
    broken = draw(scene_json, "gouraud", "--break", "gouraud-per-pixel")
    np.testing.assert_array_equal(broken, draw(scene_json, "phong"))
    assert relative_error(broken, draw(scene_json, "gouraud")).max() > 100 * TOLERANCE


def test_break_no_attenuation_keeps_only_c0(egl, exports):
    scene = canonical("spot_floor")
    scene = dataclasses.replace(scene, lights=tuple(dataclasses.replace(light, attenuation=(0.5, 0.3, 0.1))
                                                    for light in scene.lights))
    broken = draw(exports("spot_floor-attenuated", scene), "phong", "--break", "no-attenuation")
    constant = dataclasses.replace(scene, lights=tuple(dataclasses.replace(light, attenuation=(0.5, 0.0, 0.0))
                                                       for light in scene.lights))
    assert_matches_ours(broken, render(constant, shading="phong"), "phong")
    assert relative_error(broken, render(scene, shading="phong").rgb).max() > 100 * TOLERANCE


def test_shadows_are_ignored(egl, exports):
    scene = with_size(resolve_scene("directional_scene"), SIZE)
    assert any(light.shadows for light in scene.lights)
    with_flags = draw(exports("directional_scene-shadows", scene), "phong")
    np.testing.assert_array_equal(with_flags, draw(exports("directional_scene", without_shadows(scene)), "phong"))


def _bad_scene(tmp_path: Path, exports, change) -> Path:
    record = json.loads(exports("specular_sphere", canonical("specular_sphere")).read_text())
    change(record)
    meshes = exports("specular_sphere", canonical("specular_sphere")).parent / "meshes"
    (tmp_path / "meshes").mkdir(exist_ok=True)
    for mesh in meshes.iterdir():
        (tmp_path / "meshes" / mesh.name).write_bytes(mesh.read_bytes())
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(record))
    return path


def _no_mesh(record):
    record["objects"][0]["files"] = {"json": "meshes/missing.json"}


def _unknown_model(record):
    next(iter(record["materials"].values()))["model"] = "cook-torrance"


def _too_many_lights(record):
    record["lights"] = record["lights"] * 9


def _unknown_light(record):
    record["lights"][0]["type"] = "area"


@pytest.mark.parametrize("case", ["missing scene", "not json", "bad shading", "bad break", "bad specular",
                                  "png output", "missing mesh", "unknown model", "too many lights",
                                  "unknown light"])
def test_bad_input_exits_2_with_one_line(exports, tmp_path, case):
    out = tmp_path / "out.npy"
    good = exports("specular_sphere", canonical("specular_sphere"))
    broken = {"missing mesh": _no_mesh, "unknown model": _unknown_model, "too many lights": _too_many_lights,
              "unknown light": _unknown_light}
    if case in broken:
        args = [_bad_scene(tmp_path, exports, broken[case]), out]
    else:
        (tmp_path / "text.json").write_text("{not json")
        args = {"missing scene": [tmp_path / "nowhere.json", out], "not json": [tmp_path / "text.json", out],
                "bad shading": [good, out, "--shading", "toon"], "bad break": [good, out, "--break", "mirror"],
                "bad specular": [good, out, "--specular", "ward"], "png output": [good, tmp_path / "out.png"]}[case]
    done = run_renderer(*args)
    assert done.returncode == 2, done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr, done.stderr
    assert not out.exists()


def test_no_context_exits_3_with_one_line(exports, tmp_path):
    """A stand-in moderngl whose context creation fails as EGL does without a driver."""
    (tmp_path / "fake").mkdir()
    (tmp_path / "fake" / "moderngl.py").write_text(
        "def create_standalone_context(**kwargs):\n"
        "    raise Exception('requested backend egl\\neglInitialize failed (0x3001)')\n")
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "fake")}
    out = tmp_path / "out.npy"
    done = run_renderer(exports("specular_sphere", canonical("specular_sphere")), out, env=env)
    assert done.returncode == 3, done.stderr
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "eglInitialize failed" in lines[0] and "EGL" in lines[0], done.stderr
    assert not out.exists()


def test_reads_ply_meshes_as_well_as_json(egl, exports, tmp_path):
    scene = canonical("teapot")
    ply_only = export_scene(scene, tmp_path / "ply", formats=("ply",))
    assert set(json.loads(ply_only.read_text())["objects"][0]["files"]) == {"ply"}
    np.testing.assert_array_equal(draw(ply_only, "gouraud"), draw(exports("teapot", scene), "gouraud"))
