"""Each real-pipeline convention of ``examples/moderngl_renderer.py`` is named by ``harness validate`` by its
factor wherever it changes the image, and nothing is named where it does not: the whole canonical matrix
(``examples/conventions.py``, every switch × scene × mode), the README's table, scene variants where the
canonical scenes cannot tell a switch (a specular term above 1, a light behind the surface, n = 240), and the
factors' evidence in the JSON, the JUnit file and the table of a ``validate`` run."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import sys
import xml.etree.ElementTree as ET

import pytest
from environment_support import require_egl
from validate_support import EXAMPLES, MODERNGL_RENDERER, ROOT

from harness.scene.catalog import resolve_scene


@pytest.fixture(scope="module", autouse=True)
def egl():
    require_egl()


@pytest.fixture(scope="module")
def conventions():
    spec = importlib.util.spec_from_file_location("conventions", EXAMPLES / "conventions.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def canonical_rows(conventions, tmp_path_factory):
    return conventions.run(out=tmp_path_factory.mktemp("conventions"))


def test_every_switch_is_named_where_it_changes_a_canonical_case_and_nothing_elsewhere(canonical_rows):
    wrong = [(r.switch, r.scene, r.shading, r.changed, r.conventions) for r in canonical_rows if not r.right]
    assert wrong == []
    switches = {r.switch for r in canonical_rows}
    assert len(switches) == 13 and len(canonical_rows) == 24 * 11 + 8 * 2


def test_the_untouched_renderer_passes_where_it_casts_no_shadows_and_names_nothing(canonical_rows):
    untouched = [r for r in canonical_rows if r.switch == "untouched"]
    assert all(not r.conventions for r in untouched)
    assert {(r.scene, r.shading) for r in untouched if not r.passed} == {
        ("directional_scene", shading) for shading in ("flat", "gouraud", "phong")}
    assert all(r.diagnosis.startswith("shadows missing") for r in untouched if not r.passed)


def test_a_correct_png_passes_like_the_float_output(canonical_rows):
    by_case = {(r.switch, r.scene, r.shading): r for r in canonical_rows}
    for r in canonical_rows:
        if r.switch == "png-srgb":
            assert r.passed == by_case["untouched", r.scene, r.shading].passed and not r.conventions


def test_named_conventions_fail_with_their_sentence(canonical_rows):
    sentences = {"png-linear": "writes linear values as the file's codes, without the sRGB encoding a PNG holds",
                 "png-gamma": "encodes its output with a power curve γ = 2.2 instead of sRGB",
                 "encode-gamma": "encodes its output with a power curve γ = 2.2 instead of none",
                 "encode-srgb": "encodes its float output with the sRGB curve",
                 "provoking-last": "gives each triangle the colour of its last vertex",
                 "provoking-first": "gives each triangle the colour of its first vertex",
                 "separate-specular": "saturates ambient + diffuse to 1 before adding the specular term",
                 "infinite-viewer": "lights with the viewer at infinity"}
    for r in canonical_rows:
        if r.changed and r.switch in sentences:
            assert not r.passed and sentences[r.switch] in r.diagnosis, (r.switch, r.scene, r.shading, r.diagnosis)


def test_the_readmes_table_is_what_the_matrix_measures(conventions, canonical_rows):
    readme = (ROOT / "README.md").read_text()
    assert conventions.table(canonical_rows) in readme


def side_lit(scene):
    """A Blinn-Phong material with n = 4, no ambient, lit from the side: its wide lobe reaches past the
    terminator, where N·L <= 0 and cos β > 0 (what gating decides). Phong's lobe, and the canonical scenes',
    end within a few pixels of it (the rim that distances leave out)."""
    scene = dataclasses.replace(scene, materials={k: dataclasses.replace(v, ka=(0.0,) * 3, n=4.0, model="blinn-phong")
                                                  for k, v in scene.materials.items()})
    lights = tuple(dataclasses.replace(light, position=(4.0, 0.0, 0.0)) for light in scene.lights)
    return dataclasses.replace(scene, lights=lights, name="blinn_sphere_side_lit")


def bright_highlight(scene):
    """ks = 1.5: the specular term alone exceeds 1, where clamping it too differs from saturating the rest."""
    scene = dataclasses.replace(scene, materials={k: dataclasses.replace(v, ks=(1.5,) * 3)
                                                  for k, v in scene.materials.items()})
    return dataclasses.replace(scene, name="specular_sphere_bright")


@pytest.fixture(scope="module")
def variant_rows(conventions, tmp_path_factory, reference_cache):
    sphere = resolve_scene("specular_sphere")
    switches = {s.name: s for s in conventions.SWITCHES}
    rows = {}
    for scene, names in ((side_lit(sphere), ["ungated-specular"]),
                         (bright_highlight(sphere), ["separate-specular", "saturate-diffuse"]),
                         (resolve_scene("blinn_sphere"), ["max-shininess"])):
        for row in conventions.run([switches[n] for n in names], [scene], tmp_path_factory.mktemp("variants"),
                                   cache_dir=reference_cache):
            rows[row.switch, row.scene, row.shading] = row
    return rows


def test_ungated_specular_is_named_where_the_lobe_reaches_past_the_terminator(variant_rows):
    for shading in ("flat", "gouraud", "phong"):
        case = variant_rows["ungated-specular", "blinn_sphere_side_lit", shading]
        assert case.changed and case.conventions == {"gating": "ungated"} and case.right, (shading, case.diagnosis)
        assert "adds the specular term where N·L <= 0" in case.diagnosis


@pytest.mark.parametrize(("switch", "value"), [("separate-specular", "terms"), ("saturate-diffuse", "diffuse")])
def test_separate_specular_and_saturated_diffuse_are_told_apart_where_the_specular_term_exceeds_1(
        variant_rows, switch, value):
    for shading in ("gouraud", "phong"):
        case = variant_rows[switch, "specular_sphere_bright", shading]
        assert case.changed and case.conventions == {"clamp": value}, (shading, case.diagnosis)


def test_opengls_shininess_limit_is_fitted_at_128_on_the_blinn_sphere(variant_rows):
    for shading in ("flat", "gouraud", "phong"):
        case = variant_rows["max-shininess", "blinn_sphere", shading]
        assert case.changed and case.conventions == {"exponent_limit": "limited"}, (shading, case.diagnosis)
        fitted = float(case.diagnosis.split("uses exponents of at most ")[1].split(" ")[0])
        # log n is searched to 1 % (methods.LIMIT_TOLERANCE); Gouraud's and flat's few samples of the lobe
        # pin it less tightly than the per-pixel lobe.
        assert fitted == pytest.approx(128, rel=0.05 if shading == "phong" else 0.15), shading
        assert "where the scene's reach 240" in case.diagnosis


def test_each_factors_fit_and_evidence_is_in_the_json_the_junit_file_and_the_table(tmp_path, reference_cache):
    from harness.cli import main

    out = tmp_path / "validate"
    status = main(["validate", "--cmd", MODERNGL_RENDERER + " --png linear", "--output-format", "png",
                   "--scenes", "specular_sphere", "--shading", "phong", "--refs", str(ROOT / "reference" / "canonical"),
                   "--out", str(out), "--junit", str(out / "junit.xml")])
    assert status == 1
    (case,) = json.loads((out / "validate.json").read_text())["cases"]
    assert case["conventions"] == {"transfer": "linear"}
    transfer = case["method"]["factors"]["transfer"]
    assert transfer["value"] == "linear" and transfer["deviates"]
    assert transfer["distance"] < transfer["runner_up_distance"]
    assert case["identified"] == "phong, screen, linear codes"
    properties = {p.get("name"): p.get("value") for p in ET.parse(out / "junit.xml").getroot().iter("property")}
    assert properties["convention_transfer"] == "linear"
    assert properties["factor_transfer"].startswith("linear at ") and "runner-up" in properties["factor_transfer"]
    assert properties["factor_viewer"].startswith("local at ")
    assert properties["identified_method"] == "phong, screen, linear codes"


def test_allowed_conventions_are_reported_and_the_case_judged_through_them(tmp_path):
    """``--allow-other-method``: linear PNG codes are named, and the image is judged against the reference written
    alike (linear codes read back as sRGB), where its shading is right: it passes."""
    from harness.cli import main

    out = tmp_path / "validate"
    status = main(["validate", "--cmd", MODERNGL_RENDERER + " --png linear", "--output-format", "png",
                   "--scenes", "specular_sphere", "--refs", str(ROOT / "reference" / "canonical"), "--out", str(out),
                   "--allow-other-method"])
    cases = json.loads((out / "validate.json").read_text())["cases"]
    assert status == 0 and all(c["passed"] for c in cases)
    assert [c["conventions"] for c in cases] == [{"transfer": "linear"}] * 3
    assert all("linear codes (no sRGB encoding)" in c["display"] for c in cases)
