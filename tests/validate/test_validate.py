"""``harness validate``: renderers run as subprocesses through the command protocol, judged per case."""

from __future__ import annotations

import json
import math
import os
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
from validate_support import HARNESS_RASTER, NUMPY_RENDERER, ROOT, SIZE, by_shading, run_validate

from harness import refs
from harness.cli import main
from harness.validate import LOBE_FRACTION


def test_harness_rasterizer_passes_through_the_command_protocol(validate_cli):
    status, result = validate_cli(HARNESS_RASTER)
    assert status == 0
    assert sorted(by_shading(result)) == ["flat", "gouraud", "phong"]
    assert all(case["passed"] for case in result["cases"])


def test_independent_numpy_renderer_passes_every_shading_mode(validate_cli):
    # A specular sphere under a point light; a floor and sphere under a shadowing directional light; a floor
    # under a spot light: every light type, shadows, several objects.
    status, result = validate_cli(NUMPY_RENDERER, "--output-format", "npy",
                                     scenes=("specular_sphere", "directional_scene", "spot_floor"))
    assert [(c["scene"], c["shading"], c["diagnosis"]) for c in result["cases"] if not c["passed"]] == []
    assert status == 0 and len(result["cases"]) == 9


def test_png_output_of_a_correct_renderer_passes(validate_cli):
    status, result = validate_cli(HARNESS_RASTER, "--output-format", "png", "--shading", "phong")
    assert status == 0
    assert all(case["output"].endswith(".png") for case in result["cases"])


@pytest.fixture(scope="module")
def mirrored_run(tmp_path_factory, reference_cache):
    """The example renderer with ``--break mirror`` in every mode; the results and the JUnit file."""
    out = tmp_path_factory.mktemp("mirrored")
    status, result = run_validate(out, reference_cache, NUMPY_RENDERER + " --break mirror", "--output-format",
                                  "npy", "--junit", str(out / "junit.xml"))
    return status, result, out / "junit.xml"


def test_mirrored_image_is_named_mirrored_in_every_shading_mode(mirrored_run):
    status, result, _ = mirrored_run
    assert status == 1
    assert {c["shading"]: c["problem"] for c in result["cases"]} == dict.fromkeys(
        ("flat", "gouraud", "phong"), "mirrored left-right")


def test_upside_down_image_is_named_upside_down(validate_cli):
    status, result = validate_cli(NUMPY_RENDERER + " --break flip", "--output-format", "npy",
                                  "--shading", "phong")
    assert status == 1 and by_shading(result)["phong"]["problem"] == "upside down"


def test_wrong_specular_exponent_is_named_with_the_exponent_it_uses(validate_cli):
    """n/4 = 15 for the sphere's n = 60: the exponent is fitted (as an exponent limit would be), and the
    highlight fails its threshold."""
    status, result = validate_cli(NUMPY_RENDERER + " --break exponent", "--output-format", "npy",
                                  "--shading", "phong")
    case = by_shading(result)["phong"]
    assert status == 1 and case["conventions"] == {"exponent_limit": "limited"}
    assert "this renderer uses exponents of at most 15 where the scene's reach 60" in case["problem"]
    assert any(failure.startswith("rmse@highlight") for failure in case["failures"])


def test_failed_case_writes_reference_test_and_error_maps(mirrored_run):
    case = by_shading(mirrored_run[1])["phong"]
    out = mirrored_run[2].parent  # validate.json's paths are relative to its folder
    written = {Path(p).name for p in case["files"].values()}
    assert {"reference_mesh.png", "test.png", "ours.png"} <= written
    assert {f"test_vs_mesh_{kind}_error.png" for kind in ("abs", "rel", "flip")} <= written
    assert all((out / p).is_file() for p in case["files"].values())
    assert (out / case["case_dir"] / "test_vs_mesh_abs_error.exr").is_file()


def test_validate_json_paths_are_relative_to_its_folder_and_resolve_there(mirrored_run):
    case = by_shading(mirrored_run[1])["phong"]
    out = mirrored_run[2].parent
    paths = [case["case_dir"], case["output"], *case["files"].values(), *case["references"].values()]
    assert not any(Path(p).is_absolute() for p in paths)
    assert all((out / p).exists() for p in paths)


def test_junit_xml_has_one_testcase_per_case_and_the_failures(mirrored_run):
    suite = ET.parse(mirrored_run[2]).getroot()
    cases = suite.findall("testcase")
    assert suite.get("tests") == "3" and suite.get("failures") == "3"
    assert sorted(c.get("name") for c in cases) == ["flat", "gouraud", "phong"]
    assert all(c.find("failure").get("message") == "mirrored left-right" for c in cases)


def _script(tmp_path: Path, name: str, body: str) -> str:
    """A fake renderer ``{python} SCRIPT {scene} {out}`` with this body (``out``: the image path)."""
    path = tmp_path / f"{name}.py"
    path.write_text("import json, os, sys, time\nimport numpy as np\nscene, out = sys.argv[1], sys.argv[2]\n"
                    f"width, height = json.load(open(scene))['image']['width'], "
                    f"json.load(open(scene))['image']['height']\n{body}\n")
    return f"{{python}} {path} {{scene}} {{out}}"


FAULTS = {
    "crash": ("print('loading mesh', file=sys.stderr)\nprint('Segment tree overflow', file=sys.stderr)\n"
              "sys.exit(3)", "the renderer exited with status 3: Segment tree overflow"),
    "abort": ("os.abort()", "the renderer was killed by SIGABRT"),
    "no_image": ("pass", "wrote no image at"),
    "unreadable": ("open(out, 'w').write('not an image')", "unreadable image"),
    "transposed": ("np.save(open(out, 'wb'), np.zeros((width, height, 3)))",
                   f"the image is {SIZE[1]}×{SIZE[0]}, expected {SIZE[0]}×{SIZE[1]} "
                   "(width and height swapped)"),
    "nan": ("image = np.full((height, width, 3), 0.5)\nimage[:3, 0, 1] = np.nan\n"
            "np.save(open(out, 'wb'), image)",
            "3 pixels are NaN or infinite"),
    "black": ("np.save(open(out, 'wb'), np.zeros((height, width, 3)))", "the image is black"),
}


@pytest.mark.parametrize("fault", sorted(FAULTS))
def test_renderer_fault_is_reported_per_case_and_exits_1(validate_cli, tmp_path, fault):
    body, diagnosis = FAULTS[fault]
    status, result = validate_cli(_script(tmp_path, fault, body), "--output-format", "npy",
                                  "--shading", "phong")
    case = by_shading(result)["phong"]
    assert status == 1 and not case["passed"]
    assert case["diagnosis"].startswith(diagnosis)


def test_crash_shows_the_last_lines_of_stderr(validate_cli, tmp_path):
    _, result = validate_cli(_script(tmp_path, "crash", FAULTS["crash"][0]), "--shading", "phong")
    tail = by_shading(result)["phong"]["stderr_tail"].splitlines()
    assert tail[-2:] == ["loading mesh", "Segment tree overflow"]


def test_command_that_cannot_start_is_a_failed_case(validate_cli, tmp_path):
    status, result = validate_cli(f"{tmp_path / 'no-such-renderer'} {{out}}", "--shading", "phong")
    assert status == 1
    assert by_shading(result)["phong"]["diagnosis"].startswith("could not start")


def test_timeout_kills_the_renderer_and_its_children(validate_cli, tmp_path):
    pid_file = tmp_path / "child.pid"
    body = (f"import subprocess\nchild = subprocess.Popen(['sleep', '60'])\nopen({str(pid_file)!r}, 'w')"
            ".write(str(child.pid))\ntime.sleep(60)")
    start = time.perf_counter()
    status, result = validate_cli(_script(tmp_path, "hang", body), "--shading", "phong", "--timeout", "1")
    assert time.perf_counter() - start < 30  # the renderer alone would sleep for 60 s
    assert status == 1 and by_shading(result)["phong"]["diagnosis"] == "timed out after 1 s"
    child = int(pid_file.read_text())
    deadline = time.monotonic() + 5  # the orphaned grandchild is reaped by init asynchronously
    while _alive(child) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert not _alive(child)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    return Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0] != "Z"


def test_image_written_in_another_accepted_format_is_read(validate_cli, tmp_path):
    body = ("import subprocess\nfrom pathlib import Path\n"
            f"subprocess.run([sys.executable, {str(Path(NUMPY_RENDERER.split()[1]))!r}, scene, "
            "str(Path(out).with_suffix('.npy')), '--shading', 'phong'], check=True)")
    status, result = validate_cli(_script(tmp_path, "npy_instead", body), "--shading", "phong")
    assert status == 0 and by_shading(result)["phong"]["output"].endswith("render.npy")


def test_explicit_thresholds_apply_to_the_chosen_reference(validate_cli):
    _, first = validate_cli(NUMPY_RENDERER, "--output-format", "npy", "--shading", "phong")
    case = by_shading(first)["phong"]
    mesh = case["reports"]["mesh"]["interior"]["rmse"]
    truth = case["reports"]["analytic"]["interior"]["rmse"]
    assert mesh < truth  # the analytic sphere is further from any triangulation than the mesh reference
    between = math.sqrt(mesh * truth)
    args = ("--output-format", "npy", "--shading", "phong", "--fail-above", f"rmse@interior={between}")
    assert validate_cli(NUMPY_RENDERER, *args)[0] == 0
    status, result = validate_cli(NUMPY_RENDERER, *args, "--against", "analytic")
    assert status == 1
    assert by_shading(result)["phong"]["failures"][0].startswith("rmse@interior")


def test_higher_is_better_metrics_fail_below_their_threshold(validate_cli):
    status, result = validate_cli(NUMPY_RENDERER, "--output-format", "npy", "--shading", "phong",
                                     "--fail-above", "psnr=1000")
    case = by_shading(result)["phong"]
    assert status == 1 and "below the threshold" in case["failures"][0]
    assert case["location"] is None and case["diagnosis"] == case["failures"][0]  # as close to ours as can be


def test_table_and_failure_lines_are_printed_without_json(validate_cli, tmp_path, capsys):
    validate_cli(_script(tmp_path, "crash", FAULTS["crash"][0]), "--shading", "phong")
    captured = capsys.readouterr()
    assert "harness validate: 0 of 1 passed" in captured.out
    assert "FAIL" in captured.out and "specular_sphere" in captured.out
    assert "FAIL specular_sphere phong: the renderer exited with status 3" in captured.err
    assert "  Segment tree overflow" in captured.err


USAGE_ERRORS = {
    "no out placeholder": (["--cmd", "render {scene}"], "{out}"),
    "unknown placeholder": (["--cmd", "render {scene_file} {out} {shading}"],
                            "unknown placeholder {scene_file}"),
    "no shading placeholder": (["--cmd", "render {scene} {out}"], "{shading}"),
    "unbalanced quote": (["--cmd", "render '{out}"], "--cmd"),
    "bad threshold": (["--cmd", "r {out} {shading}", "--fail-above", "rmse"], "--fail-above"),
    "unknown scene": (["--cmd", "r {out} {shading}", "--scenes", "no_such_scene"], "no_such_scene"),
    "bad size": (["--cmd", "r {out} {shading}", "--size", "64by48"], "--size"),
    "bad timeout": (["--cmd", "r {out} {shading}", "--timeout", "0"], "--timeout"),
}


@pytest.mark.parametrize("mistake", sorted(USAGE_ERRORS))
def test_bad_usage_exits_2_with_one_line(capsys, tmp_path, mistake):
    args, mentioned = USAGE_ERRORS[mistake]
    assert main(["validate", "--out", str(tmp_path), *args]) == 2
    err = capsys.readouterr().err
    assert mentioned in err and len(err.strip().splitlines()) == 1


@pytest.fixture
def small_scene_file(tmp_path) -> Path:
    """specular_sphere.toml at the tests' resolution, as a file of its own (reference sets key on files)."""
    text = (ROOT / "scenes" / "specular_sphere.toml").read_text()
    path = tmp_path / "specular_sphere.toml"
    path.write_text(text.replace("width = 160", f"width = {SIZE[0]}")
                    .replace("height = 120", f"height = {SIZE[1]}"))
    return path


def test_reference_set_folder_supplies_the_references(small_scene_file, tmp_path, capsys):
    ref_set = tmp_path / "refs"
    refs.build(refs.reference_items([str(small_scene_file)], geometries=("analytic", "mesh")), ref_set)
    out = tmp_path / "out"
    argv = ["validate", "--cmd", NUMPY_RENDERER, "--output-format", "npy", "--scenes", str(small_scene_file),
            "--shading", "phong", "--refs", str(ref_set), "--out", str(out), "--json"]
    assert main(argv) == 0
    case = json.loads(capsys.readouterr().out)["cases"][0]
    assert case["references"] == {"mesh": str(ref_set / "specular_sphere@mesh.exr"),
                                  "analytic": str(ref_set / "specular_sphere.exr")}
    assert main([*argv, "--size", "32x24"]) == 2  # the set holds another resolution of the scene
    assert "another version" in capsys.readouterr().err


def test_reference_set_built_at_a_size_supplies_the_references_at_that_size(small_scene_file, tmp_path, capsys):
    ref_set = tmp_path / "refs"
    assert main(["refs", "build", str(small_scene_file), "--geometry", "both", "--size", "32x24", "--out",
                 str(ref_set)]) == 0
    argv = ["validate", "--cmd", NUMPY_RENDERER, "--output-format", "npy", "--scenes", str(small_scene_file),
            "--shading", "phong", "--refs", str(ref_set), "--out", str(tmp_path / "out"), "--json"]
    capsys.readouterr()
    assert main([*argv, "--size", "32x24"]) == 0
    assert json.loads(capsys.readouterr().out)["cases"][0]["passed"]
    assert main(argv) == 2  # the scene file's own size is not in the set
    assert "another version" in capsys.readouterr().err


def test_references_are_rendered_once_then_read_from_the_cache(tmp_path, monkeypatch):
    from harness.mitsuba import render as mitsuba_render
    from harness.scene.catalog import resolve_scene, with_size
    from harness.validate import load_reference

    scene = with_size(resolve_scene("specular_sphere"), (16, 12))
    calls = []
    real = mitsuba_render.render_scene
    monkeypatch.setattr(mitsuba_render, "render_scene", lambda *a, **k: calls.append(k) or real(*a, **k))
    first = load_reference(scene, "mesh", cache_dir=tmp_path)
    second = load_reference(scene, "mesh", cache_dir=tmp_path)
    np.testing.assert_array_equal(first.rgb, second.rgb)
    assert len(calls) == 1
    first.path.write_bytes(b"damaged")
    load_reference(scene, "mesh", cache_dir=tmp_path)
    load_reference(scene, "mesh", cache_dir=tmp_path, regenerate=True)
    assert len(calls) == 3


def test_highlight_location_covers_the_reference_specular_lobe():
    """The region named "in the highlight" is where the reference's specular term reaches LOBE_FRACTION of
    its peak, wider than the highlight mask (specular > diffuse + ambient) that a wrong n spills out of."""
    from harness.scene.catalog import resolve_scene, with_size
    from harness.validate import Reference, locate

    scene = with_size(resolve_scene("specular_sphere"), SIZE)
    from harness.mitsuba.render import render_scene

    result = render_scene(scene, geometry="mesh")
    reference = Reference(result.rgb.astype(np.float64), result.aovs, Path("-"), "mesh")
    specular = result.aovs["specular"].max(axis=-1)
    lobe = specular >= LOBE_FRACTION * specular.max()
    assert lobe.sum() > reference.masks["highlight"].sum()
    inside, outside = reference.rgb.copy(), reference.rgb.copy()
    inside[lobe] += 0.1
    outside[~lobe & reference.masks["interior"]] += 0.1
    assert locate(inside, reference.rgb, reference).startswith("in the highlight")
    assert locate(outside, reference.rgb, reference).startswith("across the shading")


def test_validate_writes_its_results_next_to_the_exported_scenes(validate_cli, tmp_path):
    validate_cli(NUMPY_RENDERER, "--output-format", "npy", "--shading", "phong")
    out = tmp_path / "validate"
    saved = json.loads((out / "validate.json").read_text())
    assert saved["cases"][0]["shading"] == "phong"
    assert (out / "scenes" / "specular_sphere" / "scene.json").is_file()
