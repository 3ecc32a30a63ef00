"""``harness stability``: the table (or JSON) of the sweep and the cosⁿα study; exit 1 on a failure, and on a
skipped row with ``--strict``."""

from __future__ import annotations

import json
from dataclasses import replace

from harness.cli import main
from harness.stability import cases


def test_stability_json_lists_every_case_on_every_backend_and_passes(sweep_rows, monkeypatch, capsys):
    monkeypatch.setattr(cases, "run_cases", lambda progress=None: sweep_rows)  # the session's sweep, run once
    assert main(["stability", "--strict", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["passed"] is True and out["skipped"] == 0
    assert {(c["backend"], c["precision"]) for c in out["cases"]} == set(cases.BACKEND_PRECISIONS)
    assert len(out["cases"]) == len(sweep_rows)
    assert set(out["summary"]) == {f"{b} {p}" for b, p in cases.BACKEND_PRECISIONS}
    for counts in out["summary"].values():
        assert counts["FAIL"] == counts["skipped"] == 0
        assert counts["accurate"] + counts["bounded only"] == len(sweep_rows) // 3
    assert 1e6 <= out["accurate_up_to_n"]["float32"] < 1e7
    naive_1e6 = [r for r in out["cos_power"] if r["n"] == 1e6 and r["alpha"] == 1e-3][0]
    assert naive_1e6["naive_error"] > 100 * naive_1e6["stable_error"]
    assert round(out["cos_power_example"]["naive_float32"], 3) == 0.621


def test_stability_table_names_each_column_and_exits_1_on_a_failing_row(sweep_rows, monkeypatch, capsys):
    row = sweep_rows[0]
    failing = replace(row, verdict=replace(row.verdict, within=False))
    monkeypatch.setattr(cases, "run_cases", lambda progress=None: [failing, *sweep_rows[1:]])
    assert main(["stability"]) == 1
    out = capsys.readouterr().out
    for column in ("case", "backend", "precision", "max error", "allowed", "accurate", "at threshold",
                   "beyond precision", "in interval?", "verdict", "naive pow", "skipped", "bounded only"):
        assert column in out, column
    assert "FAIL" in out and "1 failed" in out
    assert "float32: a highlight is accurate" in out


def test_a_skipped_row_is_not_passed_and_fails_under_strict(sweep_rows, monkeypatch, capsys):
    skipped = replace(sweep_rows[0], verdict=None, note="skipped: no JIT variant")
    assert not skipped.passed and skipped.status == "skipped"
    monkeypatch.setattr(cases, "run_cases", lambda progress=None: [skipped, *sweep_rows[1:]])
    assert main(["stability"]) == 0  # not a failure of the model, but reported
    assert "1 skipped" in capsys.readouterr().out
    assert main(["stability", "--strict"]) == 1
    assert "--strict: a skipped row fails the run" in capsys.readouterr().out
    assert main(["stability", "--strict", "--json"]) == 1
    assert json.loads(capsys.readouterr().out)["skipped"] == 1


def test_the_readmes_stability_figures_are_what_the_sweep_measures(sweep_rows):
    """Counts per row kind (deterministic: they follow from the model's bounds), the accuracy limits, the
    largest share of its allowance any backend uses and the cosⁿα study, as the README states them."""
    from readme_support import assert_near, stated, stated_number

    from harness.shading.error_model import accurate_up_to
    from harness.stability.cases import summary
    from harness.stability.cosn import cos_power_row, issue_example

    counts = summary(sweep_rows)
    cases = len({r.case for r in sweep_rows})
    assert stated(r"runs (\d+) extreme cases") == (str(cases),)
    assert stated(r"float32 and float64: (\d+) rows\)") == (str(len(sweep_rows)),)
    accurate = stated(r"Today (\d+), (\d+) and (\d+) rows are accurate")
    bounded = stated(r"rows are accurate and (\d+), (\d+) and (\d+) bounded only")
    rows = ("mitsuba float32", "raster float32", "raster float64")
    assert [counts[r]["accurate"] for r in rows] == [int(v) for v in accurate]
    assert [counts[r]["bounded only"] for r in rows] == [int(v) for v in bounded]
    assert_near(stated_number(r"accurate in float32 up to n ≈ ([\d.e+]+),"), accurate_up_to("float32"), 1.05)
    assert_near(stated_number(r"in float64 up to n ≈ ([\d.e+]+)\."), accurate_up_to("float64"), 1.05)
    assert_near(stated_number(r"The largest error of any backend is ([\d.]+) of what the model allows"),
                max(r.verdict.usage or 0.0 for r in sweep_rows if r.verdict is not None))
    example = issue_example(1e-3, 1e6)
    assert stated(r"cos\(1e-3\)\^1e6 is ([\d.]+) \(exact ([\d.]+)\) where the naive pow gives ([\d.]+);") == (
        f"{example['stable_float32']:.6f}", f"{example['exact']:.6f}", f"{example['naive_float32']:.6f}")
    row = cos_power_row(1e6, 1e-3)
    assert_near(stated_number(r"the naive form's relative error is ([\d.]+),"), row.naive_error)
    assert_near(stated_number(r"the stable form's ([\d.e-]+) \(its bound"), row.stable_error)
    assert_near(stated_number(r"\(its bound ([\d.e-]+)\)"), row.stable_bound)
