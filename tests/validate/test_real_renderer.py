"""``harness validate`` on a real OpenGL renderer (``examples/moderngl_renderer.py``) and its real-world modes:
each deviation is *named* — shadows missing, clipped 8-bit output, a "Gouraud" mode that lights per pixel,
Blinn-Phong's specular term — and a correct display-referred or Blinn-Phong renderer passes."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import pytest
from environment_support import require_egl
from validate_support import MODERNGL_RENDERER, ROOT, by_shading, run_validate

from harness.scene.catalog import resolve_scene

GL_ARGS = ("--output-format", "npy")


@pytest.fixture(scope="module", autouse=True)
def egl():
    require_egl()


@pytest.fixture(scope="module")
def float_run(tmp_path_factory, reference_cache):
    out = tmp_path_factory.mktemp("gl-float")
    return run_validate(out, reference_cache, MODERNGL_RENDERER, *GL_ARGS, "--junit", str(out / "junit.xml"),
                        scenes=("specular_sphere", "teapot", "spot_floor", "directional_scene")) + (out,)


def test_float_mode_passes_every_case_of_the_scenes_without_shadows(float_run):
    status, result, _ = float_run
    unshadowed = [c for c in result["cases"] if c["scene"] != "directional_scene"]
    assert len(unshadowed) == 9
    assert [(c["scene"], c["shading"], c["diagnosis"]) for c in unshadowed if not c["passed"]] == []
    assert all(c["identified"] == c["method"]["asked_best"] for c in unshadowed)


def test_float_mode_is_reported_as_missing_the_shadows_of_the_shadowed_scene(float_run):
    status, result, _ = float_run
    assert status == 1
    shadowed = [c for c in result["cases"] if c["scene"] == "directional_scene"]
    assert len(shadowed) == 3
    for case in shadowed:
        assert not case["passed"]
        assert case["problem"].startswith("shadows missing (light 0, directional): lit in "), case["problem"]
        (finding,) = case["shadows"]
        assert finding["region"] > 20 and finding["shadowed_in_region"] < 0.5 * finding["region"]


def test_identified_method_is_in_the_json_and_the_junit_file(float_run):
    _, result, out = float_run
    tree = ET.parse(out / "junit.xml")
    identified = {(tc.get("classname"), tc.get("name")): tc.find("properties/property[@name='identified_method']")
                  for tc in tree.getroot().iter("testcase")}
    for case in result["cases"]:
        assert identified[(f"validate.{case['scene']}", case["shading"])].get("value") == (case["identified"]
                                                                                        or "none")
    # Without its shadows the shadowed scene is still identified as the method asked: identification leaves out
    # the faces a shadow touches (the shadows are judged apart, and fail).
    assert {c["identified"]: c["shading"] for c in result["cases"] if c["scene"] == "directional_scene"} == {
        "flat": "flat", "gouraud, screen": "gouraud", "phong, screen": "phong"}


def test_8bit_output_is_diagnosed_as_clipped_and_passes_against_the_clipped_reference(validate_cli):
    status, result = validate_cli(MODERNGL_RENDERER + " --8bit", *GL_ARGS, scenes=("specular_sphere", "teapot"))
    assert status == 0, [(c["scene"], c["shading"], c["diagnosis"]) for c in result["cases"] if not c["passed"]]
    for case in result["cases"]:
        assert case["display"].startswith("display-referred output: clipped at 1 in "), case["display"]
        assert case["display"].endswith("; 8-bit quantised")
        assert "clipped" in case["reports"]["mesh"]  # the clipped pixels are reported as their own mask


def test_8bit_output_judged_as_linear_fails_in_the_highlight(validate_cli):
    """The same images with the display given as linear float (no clip, 32 bits): the old misdiagnosis."""
    status, result = validate_cli(MODERNGL_RENDERER + " --8bit", *GL_ARGS, "--output-range=-1e30,1e30",
                                  "--shading", "phong")
    (case,) = result["cases"]
    assert status == 1 and not case["passed"]


def test_gouraud_that_lights_per_pixel_is_identified_as_phong(validate_cli):
    status, result = validate_cli(MODERNGL_RENDERER + " --break gouraud-per-pixel", *GL_ARGS,
                                  "--shading", "gouraud", scenes=("specular_sphere", "teapot"))
    assert status == 1
    for case in result["cases"]:
        assert not case["passed"]
        assert case["identified"].startswith("phong, "), case["identified"]
        assert case["problem"].startswith("asked for gouraud; matches phong, ")
        assert case["problem"].endswith("this renderer lights per pixel in its Gouraud mode")


def test_gouraud_that_lights_per_pixel_passes_when_other_methods_are_allowed(validate_cli):
    status, result = validate_cli(MODERNGL_RENDERER + " --break gouraud-per-pixel", *GL_ARGS, "--shading",
                                  "gouraud", "--allow-other-method")
    (case,) = result["cases"]
    assert status == 0 and case["passed"] and case["method"]["contradicts"]


def test_blinn_phong_renderer_is_identified_on_a_phong_scene(validate_cli):
    status, result = validate_cli(MODERNGL_RENDERER + " --specular blinn-phong", *GL_ARGS, "--shading", "phong",
                                  scenes=("specular_sphere", "teapot"))
    assert status == 1
    for case in result["cases"]:
        assert case["identified"].endswith(", blinn-phong"), case["identified"]
        assert "its specular term is Blinn-Phong's (N·H)ⁿ" in case["problem"]


@pytest.fixture
def blinn_scene():
    """The specular sphere with a Blinn-Phong material (``scenes/blinn_sphere.toml``)."""
    scene = resolve_scene("blinn_sphere")
    assert {mat.model for mat in scene.materials.values()} == {"blinn-phong"}
    return str(scene.file)


def test_blinn_phong_renderer_passes_on_a_blinn_phong_scene(validate_cli, blinn_scene):
    status, result = validate_cli(MODERNGL_RENDERER, *GL_ARGS, scenes=(blinn_scene,))
    assert status == 0, [(c["shading"], c["diagnosis"]) for c in result["cases"] if not c["passed"]]
    phong = by_shading(result)["phong"]
    assert phong["identified"] == phong["method"]["asked_best"]


def test_a_phong_renderer_on_a_blinn_phong_scene_is_identified_as_phong(validate_cli, blinn_scene):
    status, result = validate_cli(MODERNGL_RENDERER + " --specular phong", *GL_ARGS, "--shading", "phong",
                                  scenes=(blinn_scene,))
    (case,) = result["cases"]
    assert status == 1 and case["identified"].endswith(", phong")
    assert "its specular term is Phong's (R·V)ⁿ" in case["problem"]


# ---------------------------------------------------------------------------------------------------------
# The README's figures: the canonical scenes at their own size, against the committed reference set


@pytest.fixture(scope="module")
def full_size(tmp_path_factory):
    """``validate`` at the canonical size, references from ``reference/canonical`` (nothing to render)."""
    from harness.cli import main
    from harness.scene.catalog import canonical_scene_paths

    def run(options: str, *args: str, scenes=None) -> dict:
        out = tmp_path_factory.mktemp("gl-full")
        status = main(["validate", "--cmd", MODERNGL_RENDERER + options, *GL_ARGS, "--refs",
                       str(ROOT / "reference" / "canonical"), "--out", str(out), "--json", *args,
                       "--scenes", *(scenes or [str(p) for p in canonical_scene_paths()])])
        assert status in (0, 1)
        return json.loads((out / "validate.json").read_text())

    return run


def examples_verdict(renderer: str) -> tuple[str, str]:
    """The row of examples/README.md's table "What real renderers get wrong" whose first cell starts so."""
    text = (ROOT / "examples" / "README.md").read_text(encoding="utf-8")
    rows = [line.split(" | ") for line in text.splitlines() if line.startswith(f"| {renderer}")]
    assert len(rows) == 1, renderer
    verdict = rows[0][1].rstrip(" |")
    result, _, diagnosis = verdict.partition(" ")
    return result, diagnosis.strip("*").split("*;")[0]


@pytest.mark.parametrize(("renderer", "options", "scene", "shading"), [
    ("draws no shadows", "", "directional_scene", "phong"),
    ("writes an 8-bit framebuffer", " --8bit", "teapot", "phong"),
    ("interpolates normals in its", " --break gouraud-per-pixel", "lowpoly_sphere", "gouraud"),
    ("uses OpenGL's Blinn-Phong term", " --specular blinn-phong", "teapot", "phong"),
    ("ignores c1 and c2", " --break no-attenuation", "specular_sphere", "phong"),
])
def test_the_examples_readmes_verdicts_are_what_validate_prints(full_size, renderer, options, scene, shading):
    (case,) = full_size(options, "--shading", shading, scenes=[scene])["cases"]
    result, diagnosis = examples_verdict(renderer)
    assert ("PASS" if case["passed"] else "FAIL") == result
    assert case["diagnosis"] == diagnosis


def test_the_readmes_real_renderer_figures_are_what_validate_says(full_size, capsys):
    from readme_support import assert_near, stated

    cases = full_size("")["cases"]
    passed, total = stated(r"float output: (\d+) of (\d+) pass;")
    assert (sum(c["passed"] for c in cases), len(cases)) == (int(passed), int(total))
    assert {c["scene"] for c in cases if not c["passed"]} == {"directional_scene"}
    (clipped,) = full_size(" --8bit", "--shading", "phong", scenes=["specular_sphere"])["cases"]
    assert clipped["passed"]
    count, peak = stated(r"clipped at 1 in (\d+) pixels where the reference reaches ([\d.]+); 8-bit quantised\* "
                         r"\(`specular_sphere`\)")
    assert clipped["display"] == (f"display-referred output: clipped at 1 in {count} pixels where the reference "
                                  f"reaches {peak}; 8-bit quantised")
    (per_pixel,) = full_size(" --break gouraud-per-pixel", "--shading", "gouraud",
                             scenes=["specular_sphere"])["cases"]
    (asked,) = stated(r"matches phong, screen \(rmse < 1e-05\) far better than gouraud, screen \(([\d.]+)\)")
    distances = per_pixel["method"]["distances"]
    assert distances["phong, screen"] < 1e-5  # float32 rounding of two renderers: what "< 1e-05" says
    assert_near(float(asked), distances["gouraud, screen"])
    capsys.readouterr()
