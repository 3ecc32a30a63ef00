"""`refs build` and `bench refs` on a real dask scheduler (`--executor dask --scheduler ADDR`), one that cannot
be reached, and builds that fail or are interrupted: what each leaves in the set's folder.

The scheduler is real: a ``LocalCluster`` on loopback (its scheduler in this process, one single-threaded worker
process) that the command line reaches over TCP, as it would a cluster started by ``dask scheduler``. Without
dask.distributed the module does not import, and its tests fail rather than skip.
"""

from __future__ import annotations

import fcntl
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import dask
import pytest
from distributed import LocalCluster

from harness import refs
from harness.atomic import is_temporary
from harness.cli import main
from harness.refs import lock

ROOT = Path(__file__).resolve().parents[2]
#: How long the command line waits for an unreachable scheduler here (dask's own default is 30 s): a refused
#: connection fails at once, so any wait only repeats the refusal.
CONNECT_TIMEOUT = "1s"
#: How long a build may take to load its scene, create its folder and take the set's lock (a fresh interpreter
#: importing the harness and Mitsuba, on a slow shared machine).
LOCK_TAKEN_TIMEOUT_S = 60.0
#: How long the interrupted build may take to unwind and exit: its render in this process ends first.
EXIT_TIMEOUT_S = 60.0
#: The ``harness`` command as its installed entry point runs it (a script calling ``main``; ``python -m
#: harness.cli`` exits another way, tested in tests/test_interrupts.py).
HARNESS = "import sys; from harness.cli import main; sys.exit(main())"


@pytest.fixture(scope="module")
def scheduler() -> str:
    """The address of a running dask scheduler on loopback with one single-threaded worker process."""
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=":0") as cluster:
        yield cluster.scheduler_address


@pytest.fixture
def closed_port() -> str:
    """A loopback address on which nothing listens: a port the system just handed out, closed again."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    return f"tcp://127.0.0.1:{port}"


def _tree(folder: Path) -> set[str]:
    return {str(p.relative_to(folder)) for p in folder.rglob("*")}


def test_refs_build_on_a_scheduler_renders_every_item_into_a_set_that_verifies(scheduler, tiny_scenes, tmp_path,
                                                                              capsys):
    out = tmp_path / "set"
    assert main(["refs", "build", str(tiny_scenes[0]), "--out", str(out), "--executor", "dask", "--scheduler",
                 scheduler, "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["items"] == ["diffuse_sphere", "diffuse_sphere@mesh"]
    assert refs.verify(out)[1] == []
    assert not (out / refs.LOCK).exists()


def test_bench_refs_on_a_scheduler_times_its_cluster_once_as_its_threads(scheduler, tiny_scenes, capsys):
    assert main(["bench", "refs", str(tiny_scenes[0]), "--executor", "dask", "--scheduler", scheduler,
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["items"] == 2 and report["executor"] == "dask"
    assert [run["workers"] for run in report["runs"]] == [1]  # the cluster's one worker thread
    assert report["runs"][0]["seconds"] > 0 and report["scaling"] == 1.0


@pytest.mark.parametrize("out_exists", [False, True], ids=["new-out", "existing-out"])
@pytest.mark.parametrize("verb", [["refs", "build", "--out", "{out}"], ["bench", "refs"]], ids=["build", "bench"])
def test_unreachable_scheduler_is_one_line_naming_it_exit_2_and_leaves_nothing(tiny_scenes, tmp_path, capsys,
                                                                               closed_port, verb, out_exists):
    out = tmp_path / "new" / "set"
    if out_exists:
        out.mkdir(parents=True)
    before = _tree(tmp_path)
    with dask.config.set({"distributed.comm.timeouts.connect": CONNECT_TIMEOUT}):
        code = main([arg.format(out=out) for arg in verb]
                    + [str(tiny_scenes[0]), "--executor", "dask", "--scheduler", closed_port])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith(f"--scheduler {closed_port}: cannot reach a dask scheduler there")
    assert _tree(tmp_path) == before  # no lock, no records' folder; a folder the build created is gone


def test_failed_build_leaves_what_it_finished_and_no_lock(tmp_path):
    out = tmp_path / "set"
    with pytest.raises(RuntimeError), lock.building(out):
        (out / refs.ITEMS_DIR).mkdir()
        (out / refs.ITEMS_DIR / "finished.json").write_text("{}")
        raise RuntimeError("the next item failed")
    assert _tree(out) == {refs.ITEMS_DIR, f"{refs.ITEMS_DIR}/finished.json"}


def test_build_lock_taken_on_a_file_just_removed_holds_the_file_there_now(tmp_path, monkeypatch):
    """The build that held the lock removed its file between this one opening it and locking it: a lock on
    the removed file would lock nothing, and a third build would take the new file beside this one."""
    flock = fcntl.flock
    first = []

    def flock_after_the_holder_ended(descriptor, operation):
        if not first:
            first.append(operation)
            (tmp_path / refs.LOCK).unlink()
        return flock(descriptor, operation)

    monkeypatch.setattr(fcntl, "flock", flock_after_the_holder_ended)
    with lock.build_lock(tmp_path):
        assert lock.build_running(tmp_path)
    assert not (tmp_path / refs.LOCK).exists()


def test_ctrl_c_during_refs_build_leaves_no_lock_and_no_folder_it_created(tiny_scenes, tmp_path):
    out = tmp_path / "new" / "set"
    # 1600x1200: the build is still at its item (seconds) when the signal comes, however soon after the lock.
    run = subprocess.Popen([sys.executable, "-c", HARNESS, "refs", "build", str(tiny_scenes[0]), "--geometry",
                            "analytic", "--size", "1600x1200", "--out", str(out)],
                           cwd=ROOT, env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL,
                           stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + LOCK_TAKEN_TIMEOUT_S
    while not (out / refs.LOCK).exists() and run.poll() is None and time.monotonic() < deadline:
        time.sleep(0.02)
    if not (out / refs.LOCK).exists():
        run.kill()
        pytest.fail(f"the build did not take the set's lock within {LOCK_TAKEN_TIMEOUT_S} s "
                    f"(exit status {run.wait()}: {run.stderr.read()})")
    run.send_signal(signal.SIGINT)
    try:
        _, err = run.communicate(timeout=EXIT_TIMEOUT_S)
    except subprocess.TimeoutExpired:
        run.kill()
        run.communicate()
        pytest.fail(f"the build was still running {EXIT_TIMEOUT_S} s after Ctrl-C")
    assert run.returncode == 130, err
    assert err == "harness: interrupted\n"
    assert not (tmp_path / "new").exists()  # nothing finished: the lock and the folders the build made are gone
    assert not [f for f in tmp_path.rglob("*") if is_temporary(f.name)]
