"""``harness bench startup`` on a fake clock (every process "takes" a time made up from its command line, so the
medians and ratios are known and nothing real is timed), and the compile probe it reads for real on one small
kernel. The real quick run is tests/test_cli_every_verb.py's; bad options are tests/test_cli_bad_inputs.py's."""

from __future__ import annotations

import json
import os
import shlex
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import pytest
from numba.core import event as numba_event

from harness.bench import _compile_probe, startup
from harness.cli import main
from harness.errors import ParameterError

ROOT = Path(__file__).resolve().parents[2]
#: The made-up seconds of one command's successive runs, times its scale: median 2, minimum 1 (the first run,
#: the untimed warm-up, takes 10: a median that counted it would show).
CYCLE = (10.0, 3.0, 1.0, 2.0)
PROBE_KERNELS = [{"kernel": "harness.raster.clip._clip_faces", "seconds": 3.0, "self_seconds": 2.5, "signatures": 2},
                 {"kernel": "harness.raster.clip._clip_polygon", "seconds": 0.5, "self_seconds": 0.5, "signatures": 2}]


class FakeRunner:
    """Runs nothing: each command's n-th run takes CYCLE[n] x a scale of its own; records every call."""

    def __init__(self, failing: str | None = None):
        self.calls: list[tuple[list[str], Path, dict]] = []
        self.failing = failing

    @staticmethod
    def scale(argv: list[str]) -> float:
        return len(" ".join(argv[1:])) / 10

    def runs_of(self, argv: list[str]) -> int:
        return sum(call[0] == argv for call in self.calls)

    def __call__(self, argv: list[str], cwd: Path, env: dict) -> startup.Run:
        seconds = CYCLE[self.runs_of(argv) % len(CYCLE)] * self.scale(argv)
        self.calls.append((argv, cwd, env))
        if "harness.bench._compile_probe" in argv:
            assert not os.listdir(env["NUMBA_CACHE_DIR"]), "a cold row's numba cache is not empty"
            report = argv[argv.index("harness.bench._compile_probe") + 1]
            (cwd / report).write_text(json.dumps({"exit_code": 0, "kernels": PROBE_KERNELS}))
        if self.failing and self.failing in " ".join(argv):
            return startup.Run(seconds, 1, "harness: it broke")
        return startup.Run(seconds, 0, None)


def rows(result: dict) -> list[dict]:
    return [*result["baselines"], *result["warm"], *(result["cold"] or []), *filter(None, [result["suite"]])]


@pytest.fixture(scope="module")
def everything() -> tuple[dict, FakeRunner]:
    runner = FakeRunner()
    return startup.bench_startup(repeats=3, cold=True, suite=True, runner=runner), runner


def test_every_row_is_its_medians_relative_to_a_baseline_of_the_same_run(everything):
    result, _ = everything
    by_name = {row["name"]: row for row in rows(result)}
    for row in rows(result):
        if row["name"] == "python" or row["name"] == "suite":
            assert row["baseline"] is None and row["ratio"] is None and row["ratio_to_python"] is None
            continue
        assert row["ratio"] == pytest.approx(row["seconds"] / by_name[row["baseline"]]["seconds"], rel=1e-12)
        assert row["ratio_to_python"] == pytest.approx(row["seconds"] / by_name["python"]["seconds"], rel=1e-12)


def test_quick_rows_are_the_median_of_their_repeats_after_one_untimed_run(everything):
    result, runner = everything
    for row in [*result["baselines"], *result["warm"]]:
        argv = next(call[0] for call in runner.calls if shlex.join(["python", *call[0][1:]]) == row["command"])
        scale = FakeRunner.scale(argv)
        assert runner.runs_of(argv) == 1 + row["repeats"] == 4
        assert (row["seconds"], row["seconds_min"]) == (pytest.approx(2 * scale), pytest.approx(scale))


def test_the_mitsuba_verbs_are_relative_to_the_mitsuba_import_and_the_cold_rows_to_the_same_command_warm(everything):
    result, _ = everything
    baselines = {row["name"]: row["baseline"] for row in rows(result)}
    assert baselines["render-mitsuba"] == baselines["doctor"] == "import-mitsuba"
    assert baselines["help"] == baselines["render-raster-phong"] == "python"
    assert {name: base for name, base in baselines.items() if name.startswith("cold-")} == {
        "cold-render-raster-phong": "render-raster-phong", "cold-render-raster-flat": "render-raster-flat",
        "cold-render-raster-gouraud": "render-raster-gouraud", "cold-compare": "compare",
        "cold-raster-compile": "raster-compile"}


def test_each_cold_row_runs_once_with_an_empty_numba_cache_of_its_own_and_reports_its_kernels(everything):
    result, runner = everything
    caches = [env["NUMBA_CACHE_DIR"] for argv, _, env in runner.calls if "harness.bench._compile_probe" in argv]
    assert len(caches) == len(set(caches)) == len(result["cold"])  # FakeRunner checks that each was empty
    assert [row["name"] for row in result["cold"]][0] == "cold-render-raster-phong"
    for row in result["cold"]:
        assert row["repeats"] == 1
        assert row["command"].startswith("NUMBA_CACHE_DIR=<empty folder> python -m harness.bench._compile_probe ")
        assert row["kernels"] == PROBE_KERNELS and row["compile_seconds"] == 3.0


def test_the_suite_runs_once_in_the_checkout_with_no_baseline(everything):
    result, runner = everything
    (argv, cwd, _), = [call for call in runner.calls if "pytest" in call[0]]
    assert argv[1:] == ["-m", "pytest", "-q", "-p", "no:cacheprovider", "tests"] and cwd == ROOT
    assert result["suite"]["repeats"] == 1 and result["suite"]["seconds"] == pytest.approx(10 * FakeRunner.scale(argv))
    assert "no baseline" in result["suite"]["note"]


def test_the_result_has_the_documented_sections_and_row_keys(everything):
    result, _ = everything
    assert set(result) == {"python", "repeats", "baselines", "warm", "cold", "suite"}
    keys = {"name", "command", "seconds", "seconds_min", "repeats", "baseline", "ratio", "ratio_to_python",
            "exit_code", "error"}
    assert all(set(row) == keys for row in [*result["baselines"], *result["warm"]])
    assert all(set(row) == keys | {"kernels", "compile_seconds"} for row in result["cold"])
    assert set(result["suite"]) == keys | {"note"}
    assert [row["name"] for row in result["warm"]] == list(startup.WARM_COMMANDS)


def test_outside_a_checkout_the_suite_is_null_with_the_reason(monkeypatch):
    monkeypatch.setattr(startup, "checkout_root", lambda: None)
    runner = FakeRunner()
    suite = startup.bench_startup(repeats=1, only=("help",), suite=True, runner=runner)["suite"]
    assert suite["seconds"] is None and suite["ratio"] is None and suite["note"].startswith("not a checkout")
    assert not any("pytest" in argv for argv, _, _ in runner.calls)


def test_only_times_the_rows_named_and_still_writes_what_they_read():
    runner = FakeRunner()
    result = startup.bench_startup(repeats=2, only=("compare",), runner=runner)
    assert [row["name"] for row in result["warm"]] == ["compare"] and result["cold"] is result["suite"] is None
    ran = [" ".join(argv) for argv, _, _ in runner.calls]
    first_compare = next(i for i, line in enumerate(ran) if " compare " in line)
    assert sum("--out out/mitsuba.exr" in line for line in ran[:first_compare]) == 1
    assert sum("--out out/raster-phong.exr" in line for line in ran[:first_compare]) == 1


def test_a_failed_run_is_reported_with_its_status_and_last_line():
    result = startup.bench_startup(repeats=1, only=("doctor", "help"), runner=FakeRunner(failing="doctor"))
    help_, doctor = result["warm"]  # in the table's order, not the option's
    assert (doctor["exit_code"], doctor["error"]) == (1, "harness: it broke")
    assert (help_["exit_code"], help_["error"]) == (0, None)


@pytest.mark.parametrize(("options", "parameter"), [({"repeats": 0}, "repeats"), ({"only": ("bogus",)}, "only")])
def test_bad_parameters_are_refused_before_anything_runs(options, parameter):
    runner = FakeRunner()
    with pytest.raises(ParameterError) as error:
        startup.bench_startup(runner=runner, **options)
    assert error.value.parameter == parameter and runner.calls == []


def test_the_table_shows_every_row_and_the_kernels_compile_seconds(monkeypatch, capsys):
    monkeypatch.setattr(startup, "run_timed", FakeRunner(failing="doctor"))
    assert main(["bench", "startup", "--repeats", "1", "--cold", "--suite"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in [*startup.WARM_COMMANDS, "cold-raster-compile", "suite"])
    assert "harness.raster.clip._clip_faces" in out and "all kernels" in out
    assert "doctor: exit 1 (harness: it broke)" in out


def test_the_json_is_strict(monkeypatch, capsys):
    def refuse(constant):
        raise AssertionError(f"not JSON: {constant}")

    monkeypatch.setattr(startup, "checkout_root", lambda: None)  # a None among the numbers
    monkeypatch.setattr(startup, "run_timed", FakeRunner())
    assert main(["bench", "startup", "--repeats", "1", "--only", "help", "--suite", "--json"]) == 0
    assert json.loads(capsys.readouterr().out, parse_constant=refuse)["suite"]["seconds"] is None


def test_the_probe_times_nested_kernels_apart(monkeypatch):
    """A kernel that compiles another inside its own compilation: ``seconds`` includes it, ``self_seconds`` not."""
    clock = iter([0.0, 1.0, 4.0, 10.0])  # outer starts, inner starts, inner ends, outer ends
    monkeypatch.setattr(_compile_probe, "time", SimpleNamespace(perf_counter=lambda: next(clock)))

    def kernel(name):
        function = type("F", (), {"__module__": "harness.fake", "__qualname__": name})
        return {"dispatcher": type("D", (), {"py_func": function})}

    times = _compile_probe._CompileTimes()
    for status, name in [("START", "outer"), ("START", "inner"), ("END", "inner"), ("END", "outer")]:
        times.notify(numba_event.Event("numba:compile", numba_event.EventStatus[status], kernel(name)))
    assert times.report() == [
        {"kernel": "harness.fake.outer", "seconds": 10.0, "self_seconds": 7.0, "signatures": 1},
        {"kernel": "harness.fake.inner", "seconds": 3.0, "self_seconds": 3.0, "signatures": 1}]


def test_the_probe_lists_a_kernel_it_compiled_and_none_loaded_from_numbas_cache(tmp_path):
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "cache"), "PYTHONPATH": str(ROOT)}
    code = "from harness.metrics.masks import _finite; _finite(1.0)"

    def probe(report: str) -> dict:
        subprocess.run([sys.executable, "-m", "harness.bench._compile_probe", report, "-c", code], cwd=tmp_path,
                       env=env, check=True)
        return json.loads((tmp_path / report).read_text())

    first, second = probe("first.json"), probe("second.json")
    (kernel,) = first["kernels"]
    assert kernel["kernel"] == "harness.metrics.masks._finite" and kernel["signatures"] == 1
    assert 0 < kernel["self_seconds"] == kernel["seconds"]
    assert second == {"exit_code": 0, "kernels": []}


def test_the_probe_passes_on_the_exit_status_of_what_it_ran(tmp_path):
    done = subprocess.run([sys.executable, "-m", "harness.bench._compile_probe", "report.json", "-c",
                           "raise SystemExit(3)"], cwd=tmp_path, env={**os.environ, "PYTHONPATH": str(ROOT)})
    assert done.returncode == 3 == json.loads((tmp_path / "report.json").read_text())["exit_code"]
