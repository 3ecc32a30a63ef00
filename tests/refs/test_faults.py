"""Worker processes killed mid-render: the item is rendered again and the set completes; an item that always
kills its worker is given up, named, after every other item is finished.

The kills are real (SIGKILL of a real worker process, local pool or dask ``LocalCluster``), made by the
fault-injection hook of :mod:`harness.refs.worker` or by :func:`_die_on` below.
"""

from __future__ import annotations

import logging
import os
import signal
import time
import uuid
from dataclasses import dataclass

import pytest

from harness import executors, refs


def _build_with_one_worker_killed(out, items, monkeypatch, executor):
    victim = items[0].key
    monkeypatch.setenv(refs.KILL_ONCE_ENV, victim)  # spawned workers inherit the environment
    manifest = refs.build(items, out, workers=2, executor=executor)
    marker = out / refs.ITEMS_DIR / f"{victim}.killed"
    assert marker.is_file(), "the hook did not kill the worker"
    # Rendered again after the kill: its record is newer than the marker made just before the kill.
    assert manifest["items"][victim]["rendered_at"] >= marker.stat().st_mtime
    assert sorted(manifest["items"]) == sorted(item.key for item in items)
    assert refs.verify(out)[1] == []
    return victim


def test_local_pool_renders_again_the_item_whose_worker_was_killed(tmp_path, tiny_items, monkeypatch, caplog):
    with caplog.at_level(logging.WARNING, logger=executors.__name__):
        victim = _build_with_one_worker_killed(tmp_path / "set", tiny_items, monkeypatch, "local")
    assert victim in caplog.text  # named among the items that were running when the pool broke


def test_dask_cluster_renders_again_the_item_whose_worker_was_killed(tmp_path, tiny_items, monkeypatch,
                                                                     caplog):
    with caplog.at_level(logging.WARNING, logger=executors.__name__):
        victim = _build_with_one_worker_killed(tmp_path / "set", tiny_items, monkeypatch, "dask")
    assert f"item {victim}: lost" in caplog.text


@dataclass(frozen=True)
class Job:
    """A stand-in item for the executors: only its key matters."""

    key: str


#: How long a job that survives works: long enough to be still running in the other worker when the doomed
#: job kills its own, so that the pool breaks under both.
JOB_S = 0.3


def _die_on(job: Job, *, doomed: str) -> str:
    """Kill the calling worker process for the job ``doomed``; return the key of any other."""
    if job.key == doomed:
        os.kill(os.getpid(), signal.SIGKILL)
    time.sleep(JOB_S)
    return job.key


@pytest.mark.parametrize("run", [executors.run_local, executors.run_dask], ids=["local", "dask"])
def test_item_that_always_kills_its_worker_is_given_up_after_the_others_finish(run):
    jobs = [Job(k) for k in "abcd"]
    finished = []
    with pytest.raises(executors.WorkerLostError, match=r"^item b: lost 2 times") as error:
        for job, result in run(_die_on, jobs, workers=2, attempts=2, doomed="b"):
            assert result == job.key
            finished.append(job.key)
    assert sorted(finished) == ["a", "c", "d"]
    assert "item a" not in str(error.value)  # its neighbour in the broken pool is not blamed


def _raise_on(job: Job, *, doomed: str, calls) -> str:
    """Raise ``ValueError`` for the job ``doomed``; every call leaves a file in the folder ``calls``."""
    (calls / f"{job.key}-{uuid.uuid4().hex}").touch()
    if job.key == doomed:
        raise ValueError(f"job {job.key} is broken")
    return job.key


@pytest.mark.parametrize("run", [executors.run_local, executors.run_dask], ids=["local", "dask"])
def test_exception_raised_by_an_item_propagates_and_is_not_retried(tmp_path, run):
    jobs = [Job(k) for k in "abc"]
    with pytest.raises(ValueError, match="job b is broken"):
        for _ in run(_raise_on, jobs, workers=2, doomed="b", calls=tmp_path):
            pass
    assert len(list(tmp_path.glob("b-*"))) == 1
