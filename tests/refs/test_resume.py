"""`harness refs build` killed with SIGKILL mid-set leaves no process behind, and run again, finishes the set
without redoing work."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import psutil

from harness import refs

ROOT = Path(__file__).resolve().parents[2]
#: How long the first run may take to finish its first item (process start, Mitsuba import, JIT).
FIRST_RECORD_TIMEOUT_S = 60.0
#: How long the workers of a killed build may take to notice and exit.
ORPHAN_EXIT_TIMEOUT_S = 10.0


def _cli(*args: str, env: dict | None = None, output: int = subprocess.PIPE) -> subprocess.Popen:
    environment = {**os.environ, "PYTHONPATH": str(ROOT), **(env or {})}
    return subprocess.Popen([sys.executable, "-m", "harness.cli", *args], cwd=ROOT, env=environment,
                            stdout=output, stderr=output, text=True)


def test_build_killed_after_its_first_item_resumes_without_rendering_finished_items(
        tmp_path, tiny_items, tiny_scenes, record_times):
    out = tmp_path / "set"
    records = out / refs.ITEMS_DIR
    # The kill below comes from this test as soon as the first record appears. Should the run outpace the
    # polling, the hook kills it (SIGKILL, from inside) while it renders the last item, so it never finishes.
    run = _cli("refs", "build", *map(str, tiny_scenes), "--out", str(out),
               env={refs.KILL_ONCE_ENV: tiny_items[-1].key})
    deadline = time.monotonic() + FIRST_RECORD_TIMEOUT_S
    while not list(records.glob("*.json")) and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    run.send_signal(signal.SIGKILL)
    _, stderr = run.communicate()
    assert run.returncode == -signal.SIGKILL, stderr
    assert not (out / refs.MANIFEST).exists()
    finished = record_times(out)
    assert 1 <= len(finished) < len(tiny_items)

    again = _cli("refs", "build", *map(str, tiny_scenes), "--out", str(out), "--json")
    stdout, stderr = again.communicate()
    assert again.returncode == 0, stderr
    assert sorted(json.loads(stdout)["items"]) == sorted(item.key for item in tiny_items)
    now = record_times(out)
    assert {name: now[name] for name in finished} == finished  # the finished items were not rendered again
    assert len(now) == len(tiny_items)

    verify = _cli("refs", "verify", str(out))
    _, stderr = verify.communicate()
    assert verify.returncode == 0, stderr


def test_pool_workers_exit_when_the_build_is_killed(tmp_path, tiny_scenes):
    # Not captured: surviving workers would hold the pipes open, and reading them would hang, not fail.
    run = _cli("refs", "build", *map(str, tiny_scenes), "--out", str(tmp_path / "set"), "--workers", "2",
               output=subprocess.DEVNULL)
    driver = psutil.Process(run.pid)
    deadline = time.monotonic() + FIRST_RECORD_TIMEOUT_S
    # The pool's two workers (and multiprocessing's resource tracker) exist before any item can finish.
    while len(driver.children(recursive=True)) < 3 and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    children = driver.children(recursive=True)
    run.send_signal(signal.SIGKILL)
    assert run.wait() == -signal.SIGKILL
    assert len(children) >= 3
    _, alive = psutil.wait_procs(children, timeout=ORPHAN_EXIT_TIMEOUT_S)
    for process in alive:  # do not leave them behind for the next test
        process.kill()
    assert alive == []


def test_a_set_resumed_from_moved_scene_files_names_them_and_verifies(tmp_path, tiny_scenes, tiny_items):
    # The same scene content elsewhere (another checkout or install, a moved folder): nothing is rendered
    # again, and the records name the files the set was last built from, so that verify can check them.
    out = tmp_path / "set"
    refs.build(tiny_items, out, variant="scalar_rgb")
    moved = tmp_path / "moved"
    moved.mkdir()
    for scene in tiny_scenes:
        (moved / scene.name).write_text(scene.read_text())
        scene.unlink()
    assert any(problem.kind == "unchecked" for problem in refs.verify(out)[1])
    rendered = []
    refs.build(refs.reference_items(sorted(moved.glob("*.toml")), geometries=("analytic", "mesh")), out,
               variant="scalar_rgb", progress=lambda event, item, record: rendered.append(event))
    assert set(rendered) == {"skip"}
    assert refs.verify(out)[1] == []
