"""``harness bench refs``: how fast reference sets build with each worker count."""

from __future__ import annotations

import tempfile
import time
from collections.abc import Iterable
from pathlib import Path

from harness.errors import ParameterError
from harness.executors import scheduler_threads
from harness.refs import Item, build, check_executor, reference_items


def bench_refs(scenes: Iterable[str | Path], workers: Iterable[int] | None = None, executor: str = "local", *,
               geometries: Iterable[str] = ("analytic", "mesh"), variant: str = "auto",
               scheduler: str | None = None, repeat: int = 1) -> dict:
    """Measure how fast reference sets build with each worker count.

    Each build runs in a fresh spawned process, as ``harness refs build`` does: the time is the whole
    :func:`build` into a fresh folder, Mitsuba's import and every worker's start-up included, since that
    is what a user waits for. An untimed build first fills Dr.Jit's on-disk kernel cache, so that no count
    pays for compiling the kernels.

    Parameters
    ----------
    scenes
        Scene files of the set.
    workers
        Worker counts to measure, in order; the first is the baseline of ``speedup``. Default ``(1, 2)``; with
        ``scheduler`` none may be given: its cluster has the workers it was started with, and is measured once,
        as many workers as it has threads.
    executor, scheduler, variant
        As for :func:`build`. A scheduler's workers are running already: their start-up is not timed.
    geometries
        As for :func:`harness.refs.reference_items`.
    repeat
        Builds per count; the fastest is kept (the others were slowed by something else).

    Returns
    -------
    dict
        ``items`` (per build), ``executor``, ``runs``: one ``{"workers", "seconds", "images_per_minute",
        "speedup"}`` per count, and ``scaling``: the last count's images per minute over the first's.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    items = reference_items(scenes, geometries=tuple(geometries))
    counts = list((1, 2) if workers is None else workers)
    if not items:
        raise ValueError("scenes: give at least one scene file")
    if not counts or min(counts) < 1:
        raise ValueError(f"workers: give worker counts of at least 1, got {counts}")
    if repeat < 1:
        raise ValueError(f"repeat: must be at least 1, got {repeat}")
    check_executor(executor, scheduler, min(counts))
    if scheduler:  # before the untimed build: an unreachable scheduler is said at once
        if workers is not None:
            raise ParameterError("workers", "a dask scheduler's cluster has the workers it was started with; "
                                            "give no worker counts with a scheduler")
        counts = [scheduler_threads(scheduler)]
        if counts == [0]:
            raise ParameterError("scheduler", "the dask scheduler there has no workers", value=scheduler)

    def timed(out: Path, n: int, chosen_executor: str, chosen_scheduler: str | None) -> float:
        with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as fresh:
            job = fresh.submit(_timed_build, items, str(out), variant, n, chosen_executor, chosen_scheduler)
            return job.result()

    runs = []
    with tempfile.TemporaryDirectory(prefix="harness-bench-refs-") as tmp:
        timed(Path(tmp, "warmup"), 1, "local", None)
        for n in counts:
            seconds = min(timed(Path(tmp, f"workers{n}-{i}"), n, executor, scheduler) for i in range(repeat))
            # Unrounded: the CLI formats them; rounded fields would no longer agree with each other.
            runs.append({"workers": n, "seconds": seconds, "images_per_minute": 60.0 * len(items) / seconds})
    for run in runs:
        run["speedup"] = run["images_per_minute"] / runs[0]["images_per_minute"]
    return {"items": len(items), "executor": executor, "runs": runs, "scaling": runs[-1]["speedup"]}


def _timed_build(items: list[Item], out: str, variant: str, workers: int, executor: str,
                 scheduler: str | None) -> float:
    start = time.perf_counter()
    build(items, out, variant=variant, workers=workers, executor=executor, scheduler=scheduler)
    return time.perf_counter() - start
