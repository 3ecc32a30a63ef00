"""`analyse` and the text outputs on a synthetic model: ratios, fronts, budgets, CSV and summary."""

from __future__ import annotations

import csv
import io
from pathlib import Path

import pytest

from harness.sweep.config import BASELINE, Config
from harness.sweep.output import analyse, csv_text, summary_text


def record(config: Config, seconds: float, flip: float, run_id: str = "run-1") -> dict:
    """A record timed ``seconds`` by the CPU clock and twice that by the wall clock."""
    return {"scene": "s", "scene_hash": "h", "run_id": run_id, "threads": 1, "key": config.key,
            "label": config.label(24), "family": "truth" if config.backend == "raster" else "path",
            "config": config.to_dict(), "cpu": {"median_s": seconds, "min_s": seconds, "first_s": seconds},
            "wall": {"median_s": 2 * seconds, "min_s": seconds, "first_s": seconds},
            "errors": {"all": {"count": 10, "flip": flip, "rmse": flip / 2}}}


def model(records: list[dict], baselines: dict[str, float]) -> dict:
    return {"preset": "quick", "path_reference_spp": 1024, "scenes": [
        {"name": "s", "tessellation": 24, "reference": "analytic truth", "notes": ["a note"],
         "records": records, "baselines": baselines}]}


LOW_RES = Config(scale=0.5)
GOURAUD = Config(shading="gouraud", tessellation=64)
PHONG_FINE = Config(tessellation=128)
RECORDS = [record(BASELINE, 2.0, 0.08), record(LOW_RES, 0.5, 0.04), record(GOURAUD, 1.0, 0.05),
           record(PHONG_FINE, 4.0, 0.01), record(Config(backend="path", spp=16), 3.0, 0.02)]


def test_budget_skips_other_resolutions_and_names_the_cheapest_config_of_each_family():
    answers = analyse(model([dict(r) for r in RECORDS], {"run-1": {"cpu": 2.0}}), metric="flip",
                      budgets=[("flip", 0.05)])["budget"]
    assert [(a["family"], a["config"], a["time_ratio"]) for a in answers] == [
        ("truth", GOURAUD.key, 0.5), ("path", Config(backend="path", spp=16).key, 1.5)]


def test_budget_that_nothing_meets_gives_no_config_and_says_so_in_the_summary():
    analysed = analyse(model([dict(r) for r in RECORDS], {"run-1": {"cpu": 2.0}}), budgets=[("flip", 0.001)])
    assert [a["config"] for a in analysed["budget"]] == [None, None]
    assert "budget flip <= 0.001 on all, s (truth): no config is under the budget" in summary_text(analysed)


def test_pareto_keys_per_family_fastest_first_at_the_scene_resolution():
    # LOW_RES would dominate GOURAUD, but it renders another image.
    analysed = analyse(model([dict(r) for r in RECORDS], {"run-1": {"cpu": 2.0}}), metric="flip")
    assert analysed["scenes"][0]["pareto"] == {"truth": [GOURAUD.key, PHONG_FINE.key],
                                               "path": [Config(backend="path", spp=16).key]}


def test_time_ratio_is_none_without_a_baseline_from_the_same_run():
    records = [record(BASELINE, 2.0, 0.08), record(GOURAUD, 1.0, 0.05, run_id="run-2")]
    analysed = analyse(model(records, {"run-1": {"cpu": 2.0}}))
    assert [r["time_ratio"] for r in analysed["scenes"][0]["records"]] == [1.0, None]


def test_csv_has_one_row_per_record_with_config_and_error_columns():
    analysed = analyse(model([dict(r) for r in RECORDS], {"run-1": {"cpu": 2.0}}))
    rows = list(csv.DictReader(io.StringIO(csv_text(analysed))))
    assert [row["key"] for row in rows] == [r["key"] for r in RECORDS]
    assert rows[2]["shading"] == "gouraud" and rows[2]["tessellation"] == "64"
    assert float(rows[2]["flip@all"]) == 0.05 and rows[2]["flip@interior"] == ""
    assert float(rows[2]["time_ratio"]) == 0.5 and float(rows[2]["cpu_median_s"]) == 1.0
    assert float(rows[2]["wall_median_s"]) == 2.0


def test_wall_clock_compares_wall_times():
    analysed = analyse(model([dict(r) for r in RECORDS], {"run-1": {"wall": 8.0}}), clock="wall")
    assert [r["seconds"] for r in analysed["scenes"][0]["records"]] == [4.0, 1.0, 2.0, 8.0, 6.0]
    assert analysed["scenes"][0]["records"][2]["time_ratio"] == 0.25


def test_cpu_clock_is_refused_for_records_timed_on_several_threads():
    records = [dict(r, threads=None) for r in RECORDS]
    with pytest.raises(ValueError, match="^clock: 'cpu' times the rendering thread only"):
        analyse(model(records, {}), clock="cpu")


@pytest.mark.parametrize(("kwargs", "parameter"), [
    ({"metric": "ssim"}, "metric"), ({"mask": "edges"}, "mask"), ({"budgets": [("psnr", 30.0)]}, "metric"),
    ({"clock": "gpu"}, "clock")])
def test_unknown_metric_or_mask_is_a_value_error(kwargs, parameter):
    with pytest.raises(ValueError, match=f"^{parameter}"):
        analyse(model([], {}), **kwargs)


def test_sweep_json_names_plots_and_scene_files_relative_to_its_folder(tmp_path, monkeypatch):
    import json

    from harness.scene.catalog import scene_path
    from harness.sweep.output import write_outputs

    analysed = analyse(model([dict(r) for r in RECORDS], {"run-1": {"cpu": 2.0}}), metric="flip")
    analysed["scenes"][0]["file"] = str(scene_path("specular_sphere").resolve())
    monkeypatch.chdir(tmp_path)
    write_outputs("out", analysed)
    assert analysed["scenes"][0]["plot"] == str(Path("out") / "s" / "pareto.png")  # as made, for the caller
    saved = json.loads((tmp_path / "out" / "sweep.json").read_text())["scenes"][0]
    assert saved["plot"] == "s/pareto.png" and (tmp_path / "out" / saved["plot"]).is_file()
    assert not Path(saved["file"]).is_absolute()
    assert (tmp_path / "out" / saved["file"]).samefile(scene_path("specular_sphere"))
