"""Where plans are recorded and reported: reference-set records, the benchmark, ``harness plan``."""

from __future__ import annotations

import json
import math

import pytest
from plan_scenes import floor, point, scene_text, sphere

from harness import refs
from harness.bench.plans import bench_plans
from harness.cli import main
from harness.plan import derive_plan, full_plan
from harness.scene import load_scene


@pytest.fixture
def set_dir(tmp_path):
    (tmp_path / "set").mkdir()
    return tmp_path / "set"


@pytest.fixture
def scene_file(tmp_path):
    path = tmp_path / "ball_on_floor.toml"
    path.write_text(scene_text(floor(), sphere(center=(0.0, 1.5, 0.0)), point(), width=16, height=12))
    return path


@pytest.mark.parametrize("geometry", ["analytic", "mesh"])
def test_item_record_holds_its_plan_and_each_backends_minimal_plan(set_dir, scene_file, geometry):
    item = refs.Item(str(scene_file), geometry=geometry)
    record = refs.render_item(item, str(set_dir))
    scene = load_scene(scene_file)
    assert record["plan"] == full_plan(scene, geometry=geometry).to_dict()
    assert record["minimal_plans"] == {"mitsuba": derive_plan(scene, geometry=geometry).to_dict(),
                                       "raster": derive_plan(scene, "raster").to_dict()}
    on_disk = json.loads((set_dir / refs.ITEMS_DIR / f"{item.key}.json").read_text())
    assert on_disk["plan"] == record["plan"] and on_disk["minimal_plans"] == record["minimal_plans"]


def test_path_item_records_no_local_model_plan_for_mitsuba(set_dir, scene_file):
    record = refs.render_item(refs.Item(str(scene_file), mode="path", spp=2), str(set_dir))
    assert record["plan"]["samples_per_pixel"] == 2
    assert sorted(record["minimal_plans"]) == ["raster"]


def test_bench_reports_the_ratio_of_medians_per_scene_and_backend(scene_file):
    result = bench_plans([scene_file], repeats=1, resolution=(16, 12))
    rec = result["scenes"]["ball_on_floor"]
    for backend in ("mitsuba", "raster"):
        entry = rec[backend]
        assert entry["ratio"] == entry["minimal_s"] / entry["full_s"]
        assert result["ratios"][backend] == pytest.approx(entry["ratio"], rel=1e-12)
        assert entry["plan"] == derive_plan(load_scene(scene_file), backend).to_dict()
    assert rec["mitsuba"]["wall_ratio"] == rec["mitsuba"]["minimal_wall_s"] / rec["mitsuba"]["full_wall_s"]
    full_variant, minimal_variant = rec["mitsuba"]["variants"]["full"], rec["mitsuba"]["variants"]["minimal"]
    assert not full_variant.endswith("_mono")
    assert minimal_variant.endswith("_mono") or minimal_variant == full_variant  # (no mono variant here)
    assert result["resolution"] == [16, 12] and all(math.isfinite(r) for r in result["ratios"].values())


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"repeats": 0}, "repeats: must be at least 1"),
    ({"backends": ["opengl"]}, "backends: each must be one of"),
])
def test_bench_rejects_bad_arguments(scene_file, kwargs, message):
    with pytest.raises(ValueError, match=message):
        bench_plans([scene_file], **kwargs)


def test_bench_needs_a_scene():
    with pytest.raises(ValueError, match="scenes: give at least one scene"):
        bench_plans([])


def test_bench_needs_distinct_scene_names(scene_file):
    with pytest.raises(ValueError, match="scenes: each needs its own name"):
        bench_plans([scene_file, scene_file])


def test_plan_verb_prints_each_backends_plan_as_json(scene_file, capsys):
    assert main(["plan", str(scene_file), "--json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    scene = load_scene(scene_file)
    assert printed == {"ball_on_floor": {b: derive_plan(scene, b).to_dict() for b in ("mitsuba", "raster")}}


def test_plan_verb_table_names_the_scene_and_its_reasons(scene_file, capsys):
    assert main(["plan", str(scene_file), "--backend", "raster"]) == 0
    out = capsys.readouterr().out
    assert "ball_on_floor" in out and "sphere1 may lie between rectangle0 and the light" in out


def test_plan_verb_missing_scene_is_exit_2(tmp_path, capsys):
    assert main(["plan", str(tmp_path / "nowhere.toml")]) == 2
    assert capsys.readouterr().err == f"{tmp_path / 'nowhere.toml'}: no such scene file\n"
