"""The integrator's modes are "direct" and "path"; "phong", the local model's former name (also a shading method
and a specular model), still works on the command line with a deprecation line and still reads in stored sets."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from harness.cli import main
from harness.imageio import read_exr
from harness.refs import Item
from harness.refs.manifest import ITEMS_DIR, complete_record
from harness.registry import DEFAULT_INTEGRATOR_MODE, INTEGRATOR_MODES, integrator_mode

ROOT = Path(__file__).resolve().parent.parent


def test_the_modes_are_direct_and_path_and_phong_is_the_former_name_of_direct():
    assert INTEGRATOR_MODES == ("direct", "path") and DEFAULT_INTEGRATOR_MODE == "direct"
    assert integrator_mode("phong") == "direct" and integrator_mode("path") == "path"


def test_mode_phong_renders_as_direct_with_one_deprecation_line(tmp_path, capsys):
    assert main(["render", "ambient_sphere", "--mode", "phong", "--out", str(tmp_path / "old.exr")]) == 0
    err = capsys.readouterr().err
    assert "harness: --mode phong is deprecated: it is called --mode direct now\n" in err
    assert main(["render", "ambient_sphere", "--mode", "direct", "--out", str(tmp_path / "new.exr")]) == 0
    assert "deprecated" not in capsys.readouterr().err
    old, new = read_exr(tmp_path / "old.exr"), read_exr(tmp_path / "new.exr")
    for channel in ("R", "G", "B"):
        np.testing.assert_array_equal(old[channel], new[channel])


def test_a_stored_record_of_mode_phong_is_a_complete_direct_item():
    committed = ROOT / "reference" / "canonical"  # complete_record only reads the set
    record = json.loads((committed / ITEMS_DIR / "ambient_sphere.json").read_text())
    assert record["item"]["mode"] == "phong"  # written before the rename
    scene_file = ROOT / "scenes" / "ambient_sphere.toml"
    assert complete_record(committed, Item(str(scene_file)), record["scene_hash"]) is not None
    assert complete_record(committed, Item(str(scene_file), mode="path", spp=4), record["scene_hash"]) is None
