"""Running a sweep: references, resume from the JSONL file, time ratios per run, real renders end to end."""

from __future__ import annotations

import csv
import json

import pytest
from PIL import Image

import harness.raster
from harness.cli import main
from harness.mitsuba.variant import configure_llvm
from harness.scene import load_scene
from harness.sweep import MASKS, METRICS
from harness.sweep import run as sweep_run
from harness.sweep.config import BASELINE, Config
from harness.sweep.output import analyse, write_outputs

SMALL_SPECULAR_SPHERE = """
[camera]
origin = [0.0, 0.0, 5.0]
target = [0.0, 0.0, 0.0]
fov = 35.0
width = {width}
height = {height}
[ambient]
intensity = 0.1
[materials.plastic]
ka = [0.2, 0.3, 0.9]
kd = [0.15, 0.25, 0.7]
ks = 0.6
n = 60.0
[[objects]]
shape = "sphere"
material = "plastic"
radius = 1.0
tessellation = 24
[[lights]]
type = "point"
position = [-3.0, 3.0, 5.0]
intensity = 45.0
attenuation = [0.0, 0.0, 1.0]
"""


@pytest.fixture
def small_sphere(write_scene):
    return write_scene(SMALL_SPECULAR_SPHERE.format(width=48, height=36), "small_sphere.toml")


class CountingMeasure:
    """Stands in for :func:`harness.sweep.run.measure_config`: no renders, a given median time per call."""

    def __init__(self, seconds=lambda config: 1.0, fail_on: Config | None = None):
        self.calls: list[Config] = []
        self.seconds, self.fail_on = seconds, fail_on

    def __call__(self, scene, config, references, repeats):
        if config == self.fail_on:
            raise KeyboardInterrupt  # the run is killed while this config renders
        self.calls.append(config)
        reference = sweep_run.reference_name(config, references.path_reference_spp)
        times = {"median_s": self.seconds(config), "min_s": 0.0, "first_s": 0.0}
        return {"key": config.key, "reference": reference, "label": config.label(), "family": "truth",
                "config": config.to_dict(), "width": 48, "height": 36, "triangles": 0, "repeats": repeats,
                "cpu": times, "wall": times, "compile_s": 0.0, "errors": {"all": {"rmse": 0.1}}}


@pytest.fixture
def counting(monkeypatch):
    def install(**kwargs):
        fake = CountingMeasure(**kwargs)
        monkeypatch.setattr(sweep_run, "measure_config", fake)
        monkeypatch.setattr(harness.raster, "compile", lambda: 0.0)
        return fake

    return install


GOURAUD_8, FLAT_8, PHONG_8 = (Config(shading=s, tessellation=8) for s in ("gouraud", "flat", "phong"))


def test_rerun_skips_every_config_already_measured(small_sphere, tmp_path, counting):
    fake = counting()
    sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8, FLAT_8])
    assert fake.calls == [BASELINE, GOURAUD_8, FLAT_8]
    fake.calls.clear()
    model = sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8, FLAT_8])
    assert fake.calls == []
    assert [r["key"] for r in model["scenes"][0]["records"]] == [c.key for c in (BASELINE, GOURAUD_8, FLAT_8)]


def test_rerun_with_a_new_config_measures_it_and_the_baseline_again(small_sphere, tmp_path, counting):
    fake = counting()
    sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8])
    fake.calls.clear()
    model = sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8, PHONG_8])
    assert fake.calls == [BASELINE, PHONG_8]
    assert len(sweep_run.read_results(tmp_path / sweep_run.RESULTS_FILE)) == 4
    assert len(model["scenes"][0]["records"]) == 3


def test_killed_run_keeps_finished_configs_and_resumes_after_them(small_sphere, tmp_path, counting):
    fake = counting(fail_on=FLAT_8)
    with pytest.raises(KeyboardInterrupt):
        sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8, FLAT_8, PHONG_8])
    with (tmp_path / sweep_run.RESULTS_FILE).open("a") as f:
        f.write('{"scene": "torn')  # a line cut short by the kill
    fake = counting()
    sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8, FLAT_8, PHONG_8])
    assert fake.calls == [BASELINE, FLAT_8, PHONG_8]


def test_changing_the_scene_measures_everything_again(small_sphere, tmp_path, counting, write_scene):
    fake = counting()
    sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8])
    fake.calls.clear()
    changed = write_scene(SMALL_SPECULAR_SPHERE.format(width=40, height=30), "small_sphere.toml")
    sweep_run.run_sweep([changed], tmp_path, configs=[GOURAUD_8])
    assert fake.calls == [BASELINE, GOURAUD_8]


def test_time_ratio_is_against_the_baseline_of_the_same_run(small_sphere, tmp_path, counting):
    counting(seconds=lambda config: 2.0 if config == BASELINE else 1.0)
    sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8])
    counting(seconds=lambda config: 4.0 if config == BASELINE else 1.0)  # a slower second run
    model = analyse(sweep_run.run_sweep([small_sphere], tmp_path, configs=[GOURAUD_8, FLAT_8]))
    ratios = {r["key"]: r["time_ratio"] for r in model["scenes"][0]["records"]}
    assert ratios == {BASELINE.key: 1.0, GOURAUD_8.key: 0.5, FLAT_8.key: 0.25}


def test_thread_count_applies_inside_the_block_and_is_restored_after():
    configure_llvm()  # before Dr.Jit is imported
    import drjit as dr

    from harness import threads as stage_threads

    before = stage_threads.thread_count(), dr.thread_count()
    with sweep_run.thread_count(1):
        assert (stage_threads.thread_count(), dr.thread_count()) == (1, 1)
    assert (stage_threads.thread_count(), dr.thread_count()) == before
    with pytest.raises(ValueError, match="^threads"):
        with sweep_run.thread_count(0):
            pass


def test_teapot_reference_is_its_mesh_at_the_reference_tessellation(scenes_dir):
    teapot = load_scene(scenes_dir / "teapot.toml")
    reference, notes = sweep_run.reference_scene(teapot)
    assert reference.objects[0].tessellation == sweep_run.REFERENCE_TESSELLATION
    assert "no analytic form" in notes[0]
    kept, plan_notes = sweep_run.applicable(teapot, [BASELINE, Config(tessellation=32), Config(tessellation=64)])
    assert kept == [BASELINE, Config(tessellation=32)]
    assert "1 configs with tessellation > 32 left out" in plan_notes[0]


def test_analytic_scene_is_its_own_reference(scenes_dir):
    sphere = load_scene(scenes_dir / "specular_sphere.toml")
    assert sweep_run.reference_scene(sphere) == (sphere, [])


def test_path_scene_scales_kd_and_ks_down_to_conserve_energy(scenes_dir):
    scene = load_scene(scenes_dir / "specular_sphere.toml")
    scaled, notes = sweep_run.energy_conserving(scene)
    before, after = scene.materials["plastic"], scaled.materials["plastic"]
    total = max(d + s for d, s in zip(before.kd, before.ks, strict=True))
    assert total > 1 and len(notes) == 1
    assert after.kd == pytest.approx([d / total for d in before.kd])
    assert after.ks == pytest.approx([s / total for s in before.ks])
    diffuse = load_scene(scenes_dir / "diffuse_sphere.toml")
    assert sweep_run.energy_conserving(diffuse) == (diffuse, [])


def test_scenes_with_one_name_are_rejected(small_sphere, tmp_path):
    copy = tmp_path / "elsewhere" / small_sphere.name
    copy.parent.mkdir()
    copy.write_text(small_sphere.read_text())
    with pytest.raises(ValueError, match="^scenes: two scenes are named 'small_sphere'"):
        sweep_run.load_scenes([small_sphere, copy])


def test_tiny_real_sweep_writes_csv_json_and_plot(small_sphere, tmp_path):
    configs = [Config(shading="gouraud", tessellation=8), Config(shading="flat", tessellation=8),
               Config(ssaa=2), Config(backend="path", spp=4)]
    model = analyse(sweep_run.run_sweep([small_sphere], tmp_path, configs=configs, repeats=2),
                    budgets=[("flip", 1.0)])
    files = write_outputs(tmp_path, model)
    assert {f.name for f in files} == {"sweep.json", "sweep.csv", "summary.txt", "pareto.png"}
    saved = json.loads((tmp_path / "sweep.json").read_text())
    records = saved["scenes"][0]["records"]
    assert [r["key"] for r in records] == [c.key for c in (BASELINE, *configs)]
    for r in records:
        assert r["width"] == 48 and r["height"] == 36 and r["threads"] == 1
        assert all(0 < r[c]["min_s"] <= r[c]["median_s"] for c in ("cpu", "wall"))
        assert set(r["errors"]) == set(MASKS) and all(r["errors"]["all"][m] is not None for m in METRICS)
    assert records[-1]["family"] == "path" and records[-1]["reference"] == "path at 1024 spp"
    with (tmp_path / "sweep.csv").open() as f:
        rows = list(csv.DictReader(f))
    assert [row["key"] for row in rows] == [r["key"] for r in records]
    assert float(rows[1]["flip@interior"]) == pytest.approx(records[1]["errors"]["interior"]["flip"])
    with Image.open(tmp_path / "small_sphere" / "pareto.png") as image:
        assert image.size[0] > 500
    summary = (tmp_path / "summary.txt").read_text()
    assert saved["scenes"][0]["summary"] and all(s in summary for s in saved["scenes"][0]["summary"])
    assert saved["budget"][0]["config"] is not None


def test_phong_error_falls_with_tessellation_on_the_specular_sphere(write_scene, tmp_path):
    scene = write_scene(SMALL_SPECULAR_SPHERE.format(width=64, height=48), "sphere.toml")
    tessellations = (8, 16, 32, 64)
    model = sweep_run.run_sweep([scene], tmp_path, configs=[Config(tessellation=t) for t in tessellations],
                                repeats=1)
    by_tessellation = {r["config"]["tessellation"]: r["errors"] for r in model["scenes"][0]["records"]}
    for mask in ("all", "interior"):
        rmse = [by_tessellation[t][mask]["rmse"] for t in tessellations]
        # Measured: 16x less from 8 to 64 segments at 160 x 120; a quarter leaves room for 64 x 48 pixels.
        assert rmse == sorted(rmse, reverse=True) and rmse[-1] < rmse[0] / 4, (mask, rmse)


@pytest.mark.slow
def test_cli_quick_sweep_answers_a_budget_and_says_when_none_is_met(small_sphere, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["sweep", str(small_sphere), "--out", str(out), "--budget", "flip=0.2", "--json"]) == 0
    answer = json.loads(capsys.readouterr().out)
    assert {(a["scene"], a["family"]) for a in answer["budget"]} == {("small_sphere", "truth"),
                                                                      ("small_sphere", "path")}
    assert all(a["config"] and a["errors"]["flip"] <= 0.2 for a in answer["budget"])
    measured = len(sweep_run.read_results(out / sweep_run.RESULTS_FILE))
    assert main(["sweep", str(small_sphere), "--out", str(out), "--budget", "rmse=1e-9"]) == 1
    captured = capsys.readouterr()
    assert "no config is under the budget" in captured.err
    assert len(sweep_run.read_results(out / sweep_run.RESULTS_FILE)) == measured  # resumed: nothing rendered


@pytest.mark.parametrize(("argv", "message"), [
    (["--budget", "psnr=30"], "--budget: expected METRIC=VALUE"),
    (["--budget", "flip=low"], "--budget: 'flip=low': 'low' is not a number"),
    (["--clock", "cpu", "--threads", "0"], "--clock cpu: times the rendering thread only"),
    (["--threads", "-1"], "--threads: must be 0 (all cores) or more"),
])
def test_cli_usage_errors_exit_2_in_one_line_before_rendering(small_sphere, tmp_path, capsys, argv, message):
    assert main(["sweep", str(small_sphere), "--out", str(tmp_path / "out"), *argv]) == 2
    err = capsys.readouterr().err
    assert err.startswith(message) and err.count("\n") == 1
    assert not (tmp_path / "out").exists()
