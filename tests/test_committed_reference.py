"""The reference set committed in reference/canonical is intact, matches today's scene files, and is what
today's plugins render; a small change to a plugin would be seen."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from environment_support import require_llvm

from harness import refs
from harness.cli import main
from harness.mitsuba.variant import select_variant
from harness.scene.catalog import CANONICAL_SCENES

ROOT = Path(__file__).resolve().parent.parent
COMMITTED = ROOT / "reference" / "canonical"


def test_the_bundled_reference_set_is_the_committed_one():
    from harness.bundled import CANONICAL_REFERENCES, SCENES_DIR

    assert CANONICAL_REFERENCES == COMMITTED and SCENES_DIR == ROOT / "scenes"


def test_committed_reference_set_verifies_against_current_scenes_from_any_folder(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # the manifest names scene files relative to the set's folder
    manifest, problems = refs.verify(COMMITTED)
    assert problems == []
    expected = {name for scene in CANONICAL_SCENES for name in (scene, f"{scene}@mesh")}
    assert set(manifest["items"]) == expected


def test_every_committed_item_renders_the_same_with_the_current_plugins(monkeypatch):
    require_llvm()  # verify renders each item in its record's variant: llvm_ad_rgb
    _, problems = refs.verify(COMMITTED, render=True)
    assert problems == []


def _scale_specular(monkeypatch, factor: float) -> None:
    from harness.plugins import phong  # imports Mitsuba: only once select_variant has configured LLVM

    original = phong.specular_factor
    monkeypatch.setattr(phong, "specular_factor", lambda wi, wo, n: original(wi, wo, n) * factor)


def _scale_point_light(monkeypatch, factor: float) -> None:
    from harness.plugins import point_light  # as above

    light = point_light.plugin_class()  # of the variant selected
    original = light._radiance_at
    monkeypatch.setattr(light, "_radiance_at", lambda self, d, to_light: original(self, d, to_light) * factor)


#: Changes a few times the error model's allowance: the model allows specular_sphere's terms, lit by a point
#: light, about 2.6e-5 of themselves here (every rounding's worst case, for the file and for the new render), so
#: the specular term scaled by 1e-4 and the point light by 1e-4 must both be reported; rounding never is (the
#: test above).
CHANGES = [(_scale_specular, 1 + 1e-4), (_scale_point_light, 1 + 1e-4)]


@pytest.mark.parametrize(("change", "factor"), CHANGES, ids=["specular", "point-light"])
def test_render_check_reports_a_small_plugin_change_as_differs(tmp_path, monkeypatch, capsys, change, factor):
    require_llvm()  # as above
    # A copy of the committed set with two of its items: one the change reaches, one it does not.
    changed, untouched = "specular_sphere", "diffuse_sphere"  # point light with a highlight; directional, matte
    manifest = json.loads((COMMITTED / refs.MANIFEST).read_text())
    manifest["items"] = {key: manifest["items"][key] for key in (changed, untouched)}
    out = tmp_path / "set"
    out.mkdir()
    for record in manifest["items"].values():
        for name in record["files"]:
            shutil.copy(COMMITTED / name, out / name)
        record["item"]["scene"] = str(COMMITTED / record["item"]["scene"])  # the committed scenes, from the copy
    (out / refs.MANIFEST).write_text(json.dumps(manifest))
    select_variant(manifest["items"][changed]["variant"])  # the variant verify renders in
    change(monkeypatch, factor)

    assert main(["refs", "verify", str(out), "--render", "--json"]) == 1
    problems = json.loads(capsys.readouterr().out)["problems"]
    assert problems and {(p["file"], p["kind"]) for p in problems} == {(f"{changed}.exr", "differs")}
    quantities = {p["detail"].split(", ")[1].split(":")[0] for p in problems}
    assert quantities & {"specular", "rgb"}
    assert not quantities & {"object_id", "position", "normal"}  # the geometry did not change
