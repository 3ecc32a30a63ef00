"""`harness refs build --workers 2` stopped by Ctrl-C (twice), or by SIGINT or SIGTERM to the driver alone,
while its workers render: it ends promptly with one line and 130 or 143, its workers with it, leaving no
temporary and a set that a second build finishes.

The scenes are canonical ones at 1600x1200, so that their items are still rendering when the signals come;
the signals are real, sent to a real process group.
"""

from __future__ import annotations

import os
import signal
import subprocess
import time
from pathlib import Path

import cli_processes
import psutil
import pytest

from harness import executors, refs
from harness.atomic import is_temporary

ROOT = Path(__file__).resolve().parents[2]
SCENES = ROOT / "scenes"
#: How long the build may take to start both workers and have them load Mitsuba (process starts, imports).
WORKERS_READY_TIMEOUT_S = 90.0
#: Once both workers have Mitsuba loaded, how long until both are surely inside their first item. A
#: 1600x1200 item takes several seconds here (the kernels alone about one), so that is still rendering.
INTO_THE_RENDER_S = 1.0
#: How long the driver may take to exit after the signal that must end it: the workers' grace, then their
#: kill, with room for a slow, shared machine.
EXIT_TIMEOUT_S = executors.STOP_GRACE_S + 8.0
#: How long the workers may take to be gone once the driver has exited (they are ended before it exits).
ORPHAN_EXIT_TIMEOUT_S = 2.0


@pytest.fixture
def big_scenes(tmp_path) -> list[Path]:
    """Two canonical scenes at 1600x1200 (ten times their width and height) in ``tmp_path/big``."""
    folder = tmp_path / "big"
    folder.mkdir()
    paths = []
    for name in ("specular_sphere", "teapot"):
        text = (SCENES / f"{name}.toml").read_text()
        big = text.replace("width = 160", "width = 1600").replace("height = 120", "height = 1200")
        assert big != text, "the canonical scene no longer has width = 160 / height = 120"
        paths.append(folder / f"{name}.toml")
        paths[-1].write_text(big)
    return paths


def _start_build(scenes: list[Path], out: Path) -> subprocess.Popen:
    """``harness refs build SCENES --out OUT --workers 2`` (four items, two queued) in a process group of its own
    (as a shell runs a foreground job), its stderr captured."""
    return cli_processes.start("refs", "build", *scenes, "--out", out, "--workers", "2", stdout=subprocess.DEVNULL)


def _has_mitsuba(process: psutil.Process) -> bool:
    try:
        return any("mitsuba" in m.path for m in process.memory_maps())
    except psutil.Error:
        return False


def _wait_for_rendering_workers(run: subprocess.Popen) -> list[psutil.Process]:
    """Every process of the build once both pool workers have loaded Mitsuba and gone into their items."""
    driver = psutil.Process(run.pid)
    deadline = time.monotonic() + WORKERS_READY_TIMEOUT_S
    while run.poll() is None and time.monotonic() < deadline:
        workers = [p for p in driver.children() if "spawn_main" in " ".join(p.cmdline())]
        if len(workers) == 2 and all(_has_mitsuba(p) for p in workers):
            time.sleep(INTO_THE_RENDER_S)
            return driver.children(recursive=True)
        time.sleep(0.2)
    run.kill()
    pytest.fail(f"the build did not start two rendering workers within {WORKERS_READY_TIMEOUT_S} s "
                f"(exit status {run.poll()})")


def _wait_for_exit(run: subprocess.Popen, after: float) -> str:
    """The driver's stderr once it has exited, failing the test if that takes longer than EXIT_TIMEOUT_S
    from ``after`` (and killing it, so that it does not outlive the test)."""
    _, stderr = cli_processes.finish(run, max(0.0, after + EXIT_TIMEOUT_S - time.monotonic()),
                                     f"the build was still running {EXIT_TIMEOUT_S} s after the signal that must "
                                     "end it")
    return stderr


def _assert_gone(processes: list[psutil.Process]) -> None:
    _, alive = psutil.wait_procs(processes, timeout=ORPHAN_EXIT_TIMEOUT_S)
    for process in alive:  # not left behind for the next test
        process.kill()
    assert alive == [], "processes of the build outlived it"


def _temporaries(out: Path) -> list[str]:
    return [f.name for folder in (out, out / refs.ITEMS_DIR) if folder.is_dir() for f in folder.iterdir()
            if is_temporary(f.name)]


def test_second_ctrl_c_ends_build_and_workers_at_once_and_the_set_takes_a_build(tmp_path, big_scenes,
                                                                               tiny_scenes):
    out = tmp_path / "set"
    run = _start_build(big_scenes, out)
    processes = _wait_for_rendering_workers(run)
    os.killpg(run.pid, signal.SIGINT)  # the terminal sends Ctrl-C to the whole foreground group
    first = time.monotonic()
    time.sleep(1.0)
    if run.poll() is None:  # the first one may already have done it all
        os.killpg(run.pid, signal.SIGINT)
    stderr = _wait_for_exit(run, first)
    assert run.returncode == 130, stderr
    assert stderr == "harness: interrupted\n"
    _assert_gone(processes)
    assert _temporaries(out) == []

    # Resumable: no build holds the set, and the next one goes on with it (with a tiny item: rendering the
    # big ones again would take long) to a set that verifies.
    manifest = refs.build(refs.reference_items(tiny_scenes[:1]), out)
    assert sorted(manifest["items"]) == ["diffuse_sphere"]
    assert refs.verify(out)[1] == []


@pytest.mark.parametrize(("signum", "status", "word"), [(signal.SIGINT, 130, "interrupted"),
                                                        (signal.SIGTERM, 143, "terminated")])
def test_signal_to_the_driver_alone_stops_its_workers_and_removes_temporaries(tmp_path, big_scenes, signum,
                                                                              status, word):
    out = tmp_path / "set"
    run = _start_build(big_scenes, out)
    processes = _wait_for_rendering_workers(run)
    # What a worker killed in the middle of writing an image leaves (the build has started: it is no stray of
    # an earlier build, which the build removes when it starts).
    stray = out / ".teapot.exr.k1ll3d00.tmp"
    stray.write_bytes(b"half an image")
    run.send_signal(signum)  # `kill PID`, or Ctrl-C to the driver only: the workers hear nothing
    stderr = _wait_for_exit(run, time.monotonic())
    assert run.returncode == status, stderr
    assert stderr == f"harness: {word}\n"
    _assert_gone(processes)
    assert _temporaries(out) == []
