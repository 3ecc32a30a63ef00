"""``harness bench startup``: how long a user waits for each verb, beside the interpreter's own start-up.

Every row times fresh processes of this interpreter (``python`` in each command is ``sys.executable``) started
from a temporary working folder that also takes their output files, with this harness first on ``PYTHONPATH``.
A row's ``seconds`` is the median of ``repeats`` runs, and its ``ratio`` is that over its baseline's median in
the same run, since the machines are noisy; ``ratio_to_python`` is the same over ``python -c pass``.

Sections of :func:`bench_startup`'s result, each a list of rows (or one row, or None when not asked for):

- ``baselines``: ``python`` (``python -c pass``), ``import-numpy``, ``import-mitsuba`` (through
  :func:`harness.mitsuba.variant.configure_llvm`, as every Mitsuba verb imports it);
- ``warm``: each verb with numba's cache warm (each command runs once untimed first); the Mitsuba verbs are
  relative to ``import-mitsuba``, the others to ``python``;
- ``cold``: the first raster render of each shading, the first ``compare`` and :func:`harness.raster.compile`,
  each in one process with an empty numba cache (a fresh ``NUMBA_CACHE_DIR``) run once, relative to the same
  command warm; ``kernels`` lists what it compiled (:mod:`harness.bench._compile_probe`) and
  ``compile_seconds`` adds up their ``self_seconds``;
- ``suite``: the test suite's wall time, run once in the checkout (no baseline; ``seconds`` None and a ``note``
  saying so where the harness is not a checkout).

Row keys: ``name``, ``command`` (the argv as a shell line), ``seconds``, ``seconds_min``, ``repeats``,
``baseline`` (the name of the row it is relative to, or None), ``ratio``, ``ratio_to_python``, ``exit_code``
(the first non-zero status of its runs, else 0) and ``error`` (that run's last line on stderr, else None).
The result also holds ``python`` (the interpreter) and ``repeats``.
"""

from __future__ import annotations

import json
import os
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

from harness.errors import ParameterError
from harness.vocabulary import SHADINGS

#: The folder holding the ``harness`` package: first on the children's path, so they run this harness.
_SOURCE = Path(__file__).resolve().parents[2]
#: The two teapot renders that ``compare`` compares (reference first), written by the warm renders.
_MITSUBA_RENDER, _RASTER_RENDER = "out/mitsuba.exr", "out/raster-phong.exr"
_CLI = ("-m", "harness.cli")
_SUITE = ("-m", "pytest", "-q", "-p", "no:cacheprovider", "tests")


@dataclass(frozen=True)
class _Command:
    name: str
    args: tuple[str, ...]  # after the interpreter
    baseline: str | None
    needs: tuple[str, ...] = ()  # the warm commands whose output files it reads


_BASELINES = (
    _Command("python", ("-c", "pass"), None),
    _Command("import-numpy", ("-c", "import numpy"), "python"),
    _Command("import-mitsuba", ("-c", "from harness.mitsuba.variant import configure_llvm; configure_llvm(); "
                                      "import mitsuba"), "python"),
)
_COMPARE_INPUTS = ("render-mitsuba", "render-raster-phong")
_WARM = (
    _Command("help", (*_CLI, "--help"), "python"),
    _Command("plan", (*_CLI, "plan", "teapot"), "python"),
    *(_Command(f"render-raster-{shading}", (*_CLI, "render", "teapot", "--backend", "raster", "--shading", shading,
                                            "--out", f"out/raster-{shading}.exr"), "python")
      for shading in SHADINGS),
    _Command("render-mitsuba", (*_CLI, "render", "teapot", "--out", _MITSUBA_RENDER), "import-mitsuba"),
    _Command("compare", (*_CLI, "compare", _MITSUBA_RENDER, _RASTER_RENDER), "python", _COMPARE_INPUTS),
    _Command("doctor", (*_CLI, "doctor"), "import-mitsuba"),
    _Command("refs-verify", (*_CLI, "refs", "verify"), "python"),
    _Command("raster-compile", ("-c", "import harness.raster; harness.raster.compile()"), "python"),
)
#: The warm rows' names, in order (what ``only`` picks from).
WARM_COMMANDS = tuple(command.name for command in _WARM)
#: The cold rows: (name, the warm row of the same command, its arguments after the interpreter); phong first.
_COLD = (
    *((f"cold-render-raster-{s}", f"render-raster-{s}", _WARM[WARM_COMMANDS.index(f"render-raster-{s}")].args)
      for s in ("phong", *(s for s in SHADINGS if s != "phong"))),
    ("cold-compare", "compare", _WARM[WARM_COMMANDS.index("compare")].args),
    ("cold-raster-compile", "raster-compile", _WARM[WARM_COMMANDS.index("raster-compile")].args),
)


class Run(NamedTuple):
    seconds: float
    exit_code: int
    error: str | None  # the last line on stderr of a failed run


#: How a row runs one process: ``(argv, cwd, env) -> Run``.
Runner = Callable[[list[str], Path, dict], Run]


def run_timed(argv: list[str], cwd: Path, env: dict) -> Run:
    """One process, its wall time from start to exit (stdout discarded)."""
    start = time.perf_counter()
    done = subprocess.run(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seconds = time.perf_counter() - start
    lines = done.stderr.strip().splitlines()
    return Run(seconds, done.returncode, lines[-1] if done.returncode and lines else None)


def checkout_root() -> Path | None:
    """The repository holding this harness when it is a checkout (its ``tests`` folder beside the package)."""
    return _SOURCE if (_SOURCE / "tests").is_dir() else None


def bench_startup(*, repeats: int = 5, cold: bool = False, suite: bool = False, only: tuple[str, ...] = (),
                  runner: Runner | None = None) -> dict:
    """Time the baselines and the warm verbs (``only`` those named, default all; with ``cold``, also the
    commands the cold rows are relative to), then the cold rows and the suite when asked; see the module.
    ``runner`` runs one process (default :func:`run_timed`)."""
    runner = runner or run_timed
    if repeats < 1:
        raise ParameterError("repeats", f"must be >= 1, got {repeats}")
    if unknown := sorted(set(only) - set(WARM_COMMANDS)):
        raise ParameterError("only", f"expected some of {', '.join(WARM_COMMANDS)}", value=", ".join(unknown))
    wanted = set(only or WARM_COMMANDS) | ({warm for _, warm, _ in _COLD} if cold else set())
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(_SOURCE), *filter(None, [os.environ.get("PYTHONPATH")])]))
    with tempfile.TemporaryDirectory(prefix="harness-bench-startup-") as tmp:
        cwd = Path(tmp)
        (cwd / "out").mkdir()
        warm = [command for command in _WARM if command.name in wanted]
        # Once untimed, inputs first: numba's cache and the OS's file cache warm, and compare's images written.
        for command in (*_BASELINES, *_WARM):
            if command in _BASELINES or command.name in wanted or any(command.name in c.needs for c in warm):
                runner([sys.executable, *command.args], cwd, env)
        result = {
            "python": sys.executable, "repeats": repeats,
            "baselines": [_timed(command, repeats, cwd, env, runner) for command in _BASELINES],
            "warm": [_timed(command, repeats, cwd, env, runner) for command in warm],
            "cold": [_cold(*row, cwd, env, runner) for row in _COLD] if cold else None,
            "suite": _suite(env, runner) if suite else None,
        }
    _relate(result)
    return result


def _row(name: str, args: tuple[str, ...], baseline: str | None, runs: list[Run], prefix: str = "") -> dict:
    failed = next((run for run in runs if run.exit_code), None)
    return {"name": name, "command": prefix + shlex.join(["python", *args]),
            "seconds": statistics.median(run.seconds for run in runs), "seconds_min": min(run.seconds for run in runs),
            "repeats": len(runs), "baseline": baseline, "exit_code": failed.exit_code if failed else 0,
            "error": failed.error if failed else None}


def _timed(command: _Command, repeats: int, cwd: Path, env: dict, runner: Runner) -> dict:
    runs = [runner([sys.executable, *command.args], cwd, env) for _ in range(repeats)]
    return _row(command.name, command.args, command.baseline, runs)


def _cold(name: str, warm: str, args: tuple[str, ...], cwd: Path, env: dict, runner: Runner) -> dict:
    """``args`` once in a process with an empty numba cache, through the compile probe."""
    report = cwd / f"{name}.json"
    probe = ("-m", "harness.bench._compile_probe", report.name, *args)
    cache = tempfile.mkdtemp(prefix="numba-cache-", dir=cwd)
    row = _row(name, probe, warm, [runner([sys.executable, *probe], cwd, dict(env, NUMBA_CACHE_DIR=cache))],
               prefix="NUMBA_CACHE_DIR=<empty folder> ")
    # No report: the process died before writing it (its exit_code and error say how).
    row["kernels"] = json.loads(report.read_text())["kernels"] if report.exists() else None
    row["compile_seconds"] = sum(k["self_seconds"] for k in row["kernels"]) if row["kernels"] is not None else None
    return row


def _suite(env: dict, runner: Runner) -> dict:
    root = checkout_root()
    if root is None:
        return {"name": "suite", "command": shlex.join(["python", *_SUITE]), "seconds": None, "seconds_min": None,
                "repeats": 0, "baseline": None, "exit_code": None, "error": None,
                "note": f"not a checkout: no tests folder beside the harness package in {_SOURCE}"}
    row = _row("suite", _SUITE, None, [runner([sys.executable, *_SUITE], root, env)])
    row["note"] = f"in {root}; no baseline (nothing else in the run is comparable)"
    return row


def _relate(result: dict) -> None:
    """Each row's ``ratio`` to its baseline's median and ``ratio_to_python``, from the medians of this run."""
    rows = [*result["baselines"], *result["warm"], *(result["cold"] or []), *filter(None, [result["suite"]])]
    seconds = {row["name"]: row["seconds"] for row in rows}

    def over(row: dict, baseline: str | None) -> float | None:
        if baseline is None or row["seconds"] is None:
            return None
        return row["seconds"] / seconds[baseline]

    for row in rows:
        row["ratio"] = over(row, row["baseline"])
        row["ratio_to_python"] = over(row, "python" if row["baseline"] else None)
