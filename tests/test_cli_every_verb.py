"""Every verb on every canonical scene, with each backend, mode, geometry and shading: exit 0, no traceback.

The scenes are copies of the canonical ones at :data:`SIZE` (the rest of each file unchanged), so that the
whole file stays affordable; verbs run in this process through :func:`harness.cli.main`, except the renderer
that ``validate`` starts (``examples/numpy_renderer.py``, as examples/README.md shows). ``stability`` is
left out (it is being rewritten) and ``demo`` has its own tests (tests/test_demo.py).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from harness.cli import main
from harness.scene import load_scene
from harness.scene.catalog import CANONICAL_SCENES
from harness.scene.energy import energy_scales

ROOT = Path(__file__).resolve().parent.parent
#: Every canonical scene is 160 x 120; at 16 x 12 each object still covers pixels (the masks, the Mach-band
#: and highlight analyses need some) and a render takes milliseconds.
SIZE = (16, 12)
NUMPY_RENDERER = f"{{python}} {ROOT / 'examples' / 'numpy_renderer.py'} {{scene}} {{out}} --shading {{shading}}"


@pytest.fixture(scope="module")
def small(tmp_path_factory) -> dict[str, Path]:
    """Scene name -> a copy of the canonical scene file at :data:`SIZE`."""
    folder = tmp_path_factory.mktemp("scenes")
    out = {}
    for name in CANONICAL_SCENES:
        text = (ROOT / "scenes" / f"{name}.toml").read_text()
        for key, value in zip(("width", "height"), SIZE, strict=True):
            text, count = re.subn(rf"(?m)^{key} = \d+$", f"{key} = {value}", text)
            assert count == 1, f"{name}.toml: expected one line '{key} = N'"
        out[name] = folder / f"{name}.toml"
        out[name].write_text(text)
    return out


def run_ok(capsys, *argv) -> tuple[str, str]:
    """``harness ARGV`` in this process: exit 0 and no traceback; returns (stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    assert code == 0, f"harness {' '.join(map(str, argv))}: exit {code}\n{err}"
    return out, err


@pytest.fixture(scope="module")
def reference_sets(small, tmp_path_factory):
    """Scene name -> (folder, exit status) of ``harness refs build`` of it (analytic and mesh), on first use."""
    root = tmp_path_factory.mktemp("refs")
    built: dict[str, tuple[Path, int]] = {}

    def build(name: str) -> tuple[Path, int]:
        if name not in built:
            out = root / name
            built[name] = out, main(["refs", "build", str(small[name]), "--geometry", "both", "--out", str(out)])
        return built[name]

    return build


def test_doctor_reports_the_variant(capsys):
    out, _ = run_ok(capsys, "doctor", "--json")
    assert json.loads(out)["variant"]


@pytest.mark.parametrize("mode", ["direct", "path"])
@pytest.mark.parametrize("geometry", ["analytic", "mesh"])
@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_render_mitsuba(small, tmp_path, capsys, name, geometry, mode):
    out = tmp_path / "image.exr"
    spp = ["--spp", "2"] if mode == "path" else []
    printed, err = run_ok(capsys, "render", small[name], "--geometry", geometry, "--mode", mode, *spp, "--out", out,
                          "--json")
    info = json.loads(printed)
    assert out.is_file() and out.with_suffix(".png").is_file()
    assert isinstance(info["render_s"], float)
    scales = energy_scales(load_scene(small[name])) if mode == "path" else []
    # Path mode says each material it scales, one line each, and nothing else.
    assert err.splitlines() == [f"harness: {s.describe(str(small[name]))}" for s in scales]
    if mode == "path":
        assert info["energy"] == {s.material: s.factor for s in scales}


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("interp", ["screen", "perspective"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_render_raster(small, tmp_path, capsys, name, shading, interp, dtype):
    out = tmp_path / "image.exr"
    run_ok(capsys, "render", small[name], "--backend", "raster", "--shading", shading, "--interp", interp,
           "--dtype", dtype, "--out", out)
    assert out.is_file() and out.with_suffix(".png").is_file()


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_render_raster_ssaa(small, tmp_path, capsys, name):
    run_ok(capsys, "render", small[name], "--backend", "raster", "--ssaa", "2", "--out", tmp_path / "image.exr")


def test_render_takes_a_bundled_scene_name(tmp_path, capsys):
    run_ok(capsys, "render", "teapot", "--backend", "raster", "--out", tmp_path / "teapot.exr")
    assert (tmp_path / "teapot.exr").is_file()


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_refs_build_and_verify(reference_sets, capsys, name):
    out, code = reference_sets(name)
    assert code == 0, capsys.readouterr().err
    run_ok(capsys, "refs", "verify", out)


def test_refs_verify_without_a_set_checks_the_shipped_canonical_references(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)  # from any folder
    out, _ = run_ok(capsys, "refs", "verify", "--json")
    assert json.loads(out) == {"ok": True, "items": 2 * len(CANONICAL_SCENES), "problems": []}  # both geometries


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_refs_build_path_mode_and_verify(small, tmp_path, capsys, name):
    out = tmp_path / "set"
    run_ok(capsys, "refs", "build", small[name], "--geometry", "analytic", "--mode", "path", "--spp", "2",
           "--out", out)
    run_ok(capsys, "refs", "verify", out)
    record = json.loads((out / "manifest.json").read_text())["items"][f"{name}@path2"]
    assert record["energy"] == {s.material: s.factor for s in energy_scales(load_scene(small[name]))}


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_compare(small, reference_sets, tmp_path, capsys, name):
    refs, code = reference_sets(name)
    assert code == 0, capsys.readouterr().err
    test = tmp_path / "raster.exr"
    run_ok(capsys, "render", small[name], "--backend", "raster", "--out", test)
    out, _ = run_ok(capsys, "compare", refs / f"{name}.exr", test, "--fail-above", "max_abs@interior=1e30",
                    "--json")
    assert json.loads(out)["failures"] == []


def test_compare_with_error_maps(reference_sets, tmp_path, capsys):
    refs, code = reference_sets("specular_sphere")
    assert code == 0, capsys.readouterr().err
    maps = tmp_path / "maps"
    run_ok(capsys, "compare", refs / "specular_sphere.exr", refs / "specular_sphere@mesh.exr", "--error-maps", maps)
    assert len(list(maps.glob("*.png"))) == len(list(maps.glob("*.exr"))) == 3


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_artefacts(small, tmp_path, capsys, name):
    # The smallest highlight sweep: one orientation, two tessellations, one exponent.
    run_ok(capsys, "artefacts", small[name], "--out", tmp_path / "art", "--orientations", "1", "--tessellation", "4",
           "--tessellation", "8", "--exponent", "30", "--no-study", "--json")
    assert (tmp_path / "art" / "artefacts.json").is_file()


@pytest.mark.parametrize("geometry", ["analytic", "mesh"])
@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_plan_by_scene_name(capsys, name, geometry):
    out, _ = run_ok(capsys, "plan", name, "--geometry", geometry, "--json")
    assert set(json.loads(out)[name]) == {"mitsuba", "raster"}


@pytest.mark.parametrize("fmt", ["obj", "ply", "json", "all"])
@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_export(small, tmp_path, capsys, name, fmt):
    run_ok(capsys, "export", small[name], "--format", fmt, "--out", tmp_path / "export", "--size", "8x6")
    assert (tmp_path / "export" / "scene.json").is_file()


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_validate_the_bundled_numpy_renderer(small, tmp_path, capsys, name):
    run_ok(capsys, "validate", "--cmd", NUMPY_RENDERER, "--scenes", small[name], "--output-format", "npy",
           "--out", tmp_path / "validate", "--cache", tmp_path / "cache", "--junit", tmp_path / "junit.xml", "--json")


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_sweep_quick(small, tmp_path, capsys, name):
    run_ok(capsys, "sweep", small[name], "--out", tmp_path / "sweep", "--repeats", "1", "--budget", "rmse=1e30",
           "--json")


def test_bench_mitsuba(capsys):
    out, _ = run_ok(capsys, "bench", "mitsuba", "--size", "16", "--repeats", "1", "--json")
    assert json.loads(out)["ratios"]


def test_bench_raster_takes_triangles_written_as_a_float(capsys):
    out, _ = run_ok(capsys, "bench", "raster", "--triangles", "1e3", "--size", "16", "--shading", "phong",
                    "--repeats", "1", "--json")
    assert len(json.loads(out)) == 1


def test_bench_plans(small, capsys):
    run_ok(capsys, "bench", "plans", *small.values(), "--size", "16x12", "--repeats", "1")


def test_bench_refs(small, capsys):
    run_ok(capsys, "bench", "refs", small["diffuse_sphere"], "--workers", "1", "--repeat", "1")


def test_bench_startup_times_the_help_beside_its_baselines(capsys):
    out, _ = run_ok(capsys, "bench", "startup", "--only", "help", "--repeats", "1", "--json")
    result = json.loads(out)
    assert [row["name"] for row in result["warm"]] == ["help"]
    assert all(row["exit_code"] == 0 for row in [*result["baselines"], *result["warm"]])


@pytest.fixture(scope="module")
def mitsuba_renders(small, tmp_path_factory):
    """Scene name -> its Mitsuba render (EXR with AOVs), on first use."""
    root = tmp_path_factory.mktemp("renders")
    done: dict[str, Path] = {}

    def render(name: str) -> Path:
        if name not in done:
            path = root / f"{name}.exr"
            assert main(["render", str(small[name]), "--out", str(path)]) == 0
            done[name] = path
        return done[name]

    return render


#: Directions to three lights around the camera's axis (+z in every canonical scene's view).
TO_LIGHTS = ("--to-light=0.5,0.3,1", "--to-light=-0.4,0.4,1", "--to-light=0.1,-0.6,1")


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_inverse_photometric(small, mitsuba_renders, tmp_path, capsys, name):
    image = mitsuba_renders(name)
    capsys.readouterr()
    # One render thrice stands in for three differently lit images: inconsistent data, which the command must
    # survive (pixels it cannot solve are flagged, not a crash).
    run_ok(capsys, "inverse", "photometric", image, image, image, "--scene", small[name], *TO_LIGHTS, "--out",
           tmp_path / "ps", "--json")


@pytest.mark.parametrize("name", CANONICAL_SCENES)
def test_inverse_fit(small, mitsuba_renders, tmp_path, capsys, name):
    image = mitsuba_renders(name)
    capsys.readouterr()
    scene = load_scene(small[name])
    # kd shapes direct light only: the ambient-only scene fits ka (kd there is refused, see test_cli_bad_inputs).
    param = "kd" if scene.lights else "ka"
    run_ok(capsys, "inverse", "fit", image, "--scene", small[name], "--params", param, "--material",
           next(iter(scene.materials)), "--iterations", "2", "--out", tmp_path / "fit", "--json")

