"""The accuracy study: its files, and the trends it is meant to show."""

from __future__ import annotations

import csv

import pytest

from harness.inverse.study import COLUMNS, accuracy_study


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    out = tmp_path_factory.mktemp("study")
    return out, accuracy_study(out, quick=True)


def _rows(result, factor, solver="robust"):
    return {r["value"]: r for r in result["rows"] if r["factor"] == factor and r["solver"] == solver}


@pytest.mark.slow
def test_study_writes_its_table_plot_and_data(study):
    out, result = study
    for name in result["files"]:
        assert (out / name).stat().st_size > 0
    with open(out / "accuracy.csv") as stream:
        table = list(csv.DictReader(stream))
    assert len(table) == len(result["rows"]) and list(table[0]) == list(COLUMNS)
    assert result["markdown"] == (out / "accuracy.md").read_text()
    assert result["markdown"].count("\n| noise |") == len(_rows(result, "noise"))


@pytest.mark.slow
def test_study_error_grows_with_noise_and_shrinks_with_more_lights(study):
    _, result = study
    noise = _rows(result, "noise")
    levels = sorted(noise)
    assert all(noise[a]["mean_deg"] < noise[b]["mean_deg"] for a, b in zip(levels, levels[1:], strict=False))
    lights = _rows(result, "lights")
    assert lights[12]["mean_deg"] < lights[6]["mean_deg"] < lights[3]["mean_deg"]


@pytest.mark.slow
def test_study_shows_what_rejection_and_flags_protect_from(study):
    _, result = study
    robust, plain = _rows(result, "ks (n=20)")[0.3], _rows(result, "ks (n=20)", "plain")[0.3]
    assert robust["all_mean_deg"] < plain["all_mean_deg"] / 5  # measured 0.12° vs 1.7°
    assert _rows(result, "coplanar tilt (deg), σ=0.01")[0.0]["valid_fraction"] == 0.0
    shadows = _rows(result, "cast shadows (floor, σ=0.01)")
    assert shadows["shadow test"]["all_p95_deg"] < shadows["no shadow test"]["all_p95_deg"] / 10


@pytest.mark.slow
def test_study_material_fits_meet_the_brief(study):
    _, result = study
    fits = {f["fit"]: f for f in result["fits"]}
    assert max(fits["LM, σ=0"][k] for k in ("kd_error", "ks_error", "n_error")) < 1e-5  # float32 rendering
    noisy = fits["LM, σ=0.01"]
    assert noisy["kd_error"] < 0.02 and noisy["ks_error"] < 0.05 and noisy["n_error"] < 0.10  # the brief


@pytest.mark.slow
def test_the_readmes_inverse_table_is_what_the_study_measures(study):
    """Normal errors (mean / p95 over every recoverable pixel, flagged ones included) and the material fits."""
    from readme_support import assert_near, stated

    _, result = study

    def check(pattern: str, *rows: dict) -> None:
        numbers = [float(v) for v in stated(pattern)]
        measured = [v for r in rows for v in (r["all_mean_deg"], r["all_p95_deg"])]
        for readme_value, value in zip(numbers, measured, strict=True):
            assert_near(readme_value, value)

    number = r"([\d.e-]+)"
    check(rf"\| noise-free, Lambertian \| {number} / {number} \|", _rows(result, "noise")[0.0])
    noise = _rows(result, "noise")
    check(rf"\| noise σ = 0.01 / 0.05 \| {number} / {number}, {number} / {number} \|", noise[0.01], noise[0.05])
    lights = _rows(result, "lights")
    check(rf"\| 3 / 12 lights \(σ = 0.01\) \| {number} / {number}, {number} / {number} \|", lights[3], lights[12])
    check(rf"\| ks = 0.3, n = 20: robust / plain least squares \| {number} / {number}, {number} / {number} \|",
          _rows(result, "ks (n=20)")[0.3], _rows(result, "ks (n=20)", "plain")[0.3])
    check(rf"\| n = 1 \(a broad lobe looks diffuse\) \| {number} / {number} \|", _rows(result, "n (ks=0.3)")[1.0])
    assert _rows(result, "coplanar tilt (deg), σ=0.01")[0.0]["valid_fraction"] == 0.0  # "every pixel flagged"
    fits = {f["fit"]: f for f in result["fits"]}
    kd, ks, n = (float(v) for v in stated(r"at σ = 0.01 kd within ([\d.]+) %, ks ([\d.]+) %, n ([\d.]+) %"))
    noisy = fits["LM, σ=0.01"]
    for readme_value, name in ((kd, "kd_error"), (ks, "ks_error"), (n, "n_error")):
        assert_near(readme_value / 100, noisy[name])
    assert stated(r"Material fit from a wrong start \(Levenberg–Marquardt, (\d+) iterations\)")[0] == str(
        fits["LM, σ=0.01"]["iterations"])
    width, height, lights_count = stated(r"On (\d+)×(\d+) renders of a sphere with (\d+) lights")
    assert (int(width), int(height)) == (result["setup"]["width"], result["setup"]["height"])
    assert int(lights_count) == result["setup"]["baseline"]["lights"]
