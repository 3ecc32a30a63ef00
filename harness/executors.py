"""Run one function over many items in worker processes, and survive workers that die.

Two executors share one contract: ``fn(item, **kwargs)`` is called once per item (in a worker process, so
``fn``, the items and the keyword arguments must be picklable and ``fn`` importable there), the
``(item, result)`` pairs are yielded in the order the items finish, and

- an exception *raised* by ``fn`` is deterministic (a bad scene, a bug): it propagates to the caller at
  once, the items not yet started are cancelled, and nothing is retried;
- a worker process that *dies* (killed, out of memory, a crash in native code) costs only the items it was
  running: they run again. An item whose worker died ``attempts`` times is given up; the other items are
  finished first, then :class:`WorkerLostError` names the items given up.

- ``KeyboardInterrupt`` (Ctrl-C, or SIGTERM under :func:`harness.interrupts.handled`) in the caller, or from
  an item whose worker was interrupted, stops the run: :func:`run_local` tells its workers to stop
  (SIGTERM: each removes its temporaries and exits), kills those still there after :data:`STOP_GRACE_S` or
  at a second interrupt, and raises the interrupt once none is left. So does a caller that stops early
  (closes the iterator, as a ``with contextlib.closing(...)`` does on an exception).

:func:`run_local` uses a :class:`~concurrent.futures.ProcessPoolExecutor` with the ``spawn`` start
method (Dr.Jit's thread pool and JIT state do not survive ``fork``); a broken pool is replaced by a new
one. :func:`run_dask` uses ``dask.distributed``: a ``LocalCluster`` of single-threaded worker processes,
or the cluster of an existing scheduler.
"""

from __future__ import annotations

import contextlib
import logging
import multiprocessing as mp
import threading
import time
import warnings
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from multiprocessing.connection import wait as wait_for_ready
from typing import Any, Protocol, TypeVar

from harness.errors import ParameterError

#: How many times an item may die with its worker before the run gives up on it.
ATTEMPTS = 3
#: Seconds that workers told to stop (SIGTERM) have to exit before they are killed. A worker's handler runs
#: between two Python bytecodes, so one inside a render kernel answers when the kernel ends: a 1600x1200
#: item's kernels take about a second here. What a killed worker leaves, the build removes.
STOP_GRACE_S = 2.0

log = logging.getLogger(__name__)


class Keyed(Protocol):
    """An item with a ``key``: a short unique name used in logs and error messages."""

    @property
    def key(self) -> str: ...


ItemT = TypeVar("ItemT", bound=Keyed)


class WorkerLostError(RuntimeError):
    """Items whose worker process died ``attempts`` times; every other item was finished."""


def _check(workers: int, attempts: int) -> None:
    if workers < 1:
        raise ParameterError("workers", f"must be at least 1, got {workers}")
    if attempts < 1:
        raise ValueError(f"attempts: must be at least 1, got {attempts}")


class _Losses:
    """How often each item died with its worker, and the items given up."""

    def __init__(self, attempts: int):
        self.attempts = attempts
        self.counts: dict[str, int] = {}
        self.given_up: dict[str, str] = {}

    def charge(self, item: Keyed, reason: str) -> bool:
        """Count one loss of ``item``; returns whether to run it again."""
        lost = self.counts[item.key] = self.counts.get(item.key, 0) + 1
        if lost >= self.attempts:
            self.given_up[item.key] = f"lost {lost} times, {reason}"
            log.error("item %s: lost %d times, %s; giving up on it", item.key, lost, reason)
            return False
        log.warning("item %s: lost, %s; retrying (attempt %d of %d)",
                    item.key, reason, lost + 1, self.attempts)
        return True

    def raise_if_any(self) -> None:
        if self.given_up:
            raise WorkerLostError(
                "; ".join(f"item {key}: {why}" for key, why in self.given_up.items())
                + ". Every other item is finished and kept: fix the cause and run the build again to finish."
            )


# -- local process pool -----------------------------------------------------------------------------------

# In a pool worker: the queue on which each task announces, before it starts, the index of its item, so that
# the driver can tell the items a dead worker was running from those that were only queued.
_started_queue = None


def _init_worker(queue) -> None:
    from harness import interrupts
    from harness.errors import one_line_warnings

    global _started_queue
    _started_queue = queue
    interrupts.install_worker()
    warnings.showwarning = one_line_warnings(warnings.showwarning)
    threading.Thread(target=_exit_with_parent, name="exit-with-parent", daemon=True).start()


def _exit_with_parent() -> None:
    """End this worker when the driver dies (``kill -9``): an idle pool worker would otherwise wait forever
    for work, since it holds both ends of the pool's call queue itself. Its writes in progress go with it."""
    from harness import interrupts

    wait_for_ready([mp.parent_process().sentinel])
    interrupts.exit_now(1)


def _announce_and_call(fn: Callable, index: int, item: Any, kwargs: dict) -> Any:
    from harness import interrupts

    _started_queue.put(index)
    with interrupts.worker_task():
        return fn(item, **kwargs)


def run_local(fn: Callable[..., Any], items: Sequence[ItemT], *, workers: int = 1, attempts: int = ATTEMPTS,
              **kwargs) -> Iterator[tuple[ItemT, Any]]:
    """Call ``fn(item, **kwargs)`` for every item in a pool of ``workers`` spawned processes.

    When a worker dies the pool breaks, and every item running in it is lost: the dead worker's and its
    neighbours' alike. So that a death is blamed on the right item, the items that were running are run
    again one at a time, in a single-worker pool; only a death there (or in any single-worker pool)
    counts against an item. Items that had not started are submitted again.

    Parameters
    ----------
    fn
        A module-level function (the workers import it by name).
    items
        What to work on; each has a unique ``key``.
    workers
        Number of worker processes. ``1`` calls ``fn`` in this process, one item after the other (no
        retries: a crash there ends the run itself).
    attempts
        How many times an item may kill its worker on its own before it is given up.
    **kwargs
        Passed to every call of ``fn``.

    Yields
    ------
    tuple
        ``(item, fn(item, **kwargs))`` as each item finishes.

    Raises
    ------
    WorkerLostError
        After every other item is finished, when some were given up.
    """
    _check(workers, attempts)
    if workers == 1:
        for item in items:
            yield item, fn(item, **kwargs)
        return
    pending = list(range(len(items)))
    suspects: set[int] = set()
    losses = _Losses(attempts)
    while pending:
        isolating = [i for i in pending if i in suspects]
        batch = isolating or pending
        width = 1 if isolating else min(workers, len(batch))
        lost, running = yield from _pool_round(fn, items, batch, width, kwargs)
        pending = [i for i in pending if i not in batch or i in lost]
        if not lost:
            continue
        if not running:  # the pool failed before any item started: charge them all, so that this ends
            dropped = [i for i in lost if not losses.charge(
                items[i], "the process pool broke before any item started (can the worker processes start?)")]
        elif width == 1:  # one worker, one item at a time: the last item that started killed it
            culprit = running[-1]
            dropped = [] if losses.charge(items[culprit], "its worker process died while it ran on its own") \
                else [culprit]
        else:
            log.warning("a worker process died while running %s; running them again one at a time",
                        ", ".join(items[i].key for i in running))
            suspects.update(running)
            dropped = []
        pending = [i for i in pending if i not in dropped]
    losses.raise_if_any()


def _pool_round(fn: Callable, items: Sequence, batch: list[int], workers: int, kwargs: dict):
    """Run the items ``batch`` (indices) in a fresh pool, yielding ``(item, result)`` as they finish.

    Returns (as the generator's value) the indices lost to a broken pool, and those of them that had
    started, in the order they started.
    """
    context = mp.get_context("spawn")
    started = context.SimpleQueue()
    order: list[int] = []
    lost: list[int] = []

    def drain() -> None:  # as we go, too: a full pipe would block the workers
        while not started.empty():
            order.append(started.get())

    pool = ProcessPoolExecutor(max_workers=workers, mp_context=context, initializer=_init_worker,
                               initargs=(started,))
    stopped = False
    try:
        futures = {}
        for index in batch:
            try:
                futures[pool.submit(_announce_and_call, fn, index, items[index], kwargs)] = index
            except BrokenProcessPool:  # broke while submitting: the rest were never queued
                lost.append(index)
        waiting = set(futures)
        while waiting:
            done, waiting = wait(waiting, return_when=FIRST_COMPLETED)
            drain()
            for future in done:
                index = futures[future]
                try:
                    result = future.result()
                except BrokenProcessPool:
                    lost.append(index)
                    continue
                yield items[index], result
    except (KeyboardInterrupt, GeneratorExit):  # interrupted, here or in the caller (which closes us then)
        _stop_workers(pool)
        stopped = True
        raise
    finally:
        # On an exception of an item the queued items are dropped and the running ones finish: their results
        # are written atomically, so they are not wasted. Unless interrupted meanwhile.
        try:
            pool.shutdown(wait=True, cancel_futures=True)
        except KeyboardInterrupt:
            if not stopped:
                _stop_workers(pool)
            raise
        finally:
            drain()
            started.close()
    return sorted(lost), [i for i in order if i in lost]


def _stop_workers(pool: ProcessPoolExecutor) -> None:
    """End the pool's worker processes: SIGTERM, then SIGKILL for those left after :data:`STOP_GRACE_S` or
    at a second ``KeyboardInterrupt``; returns once every one has exited."""
    # The pool has no public way to its processes before Python 3.14 (terminate_workers); _processes is
    # what that method uses.
    processes = list((pool._processes or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.terminate()
    # Sentinels, not is_alive(): the pool's own thread may reap a process first, and is_alive() then errs.
    alive = {process.sentinel: process for process in processes}
    deadline = time.monotonic() + STOP_GRACE_S
    try:
        while alive and time.monotonic() < deadline:
            for sentinel in wait_for_ready(list(alive), deadline - time.monotonic()):
                del alive[sentinel]
    except KeyboardInterrupt:  # a second Ctrl-C: no more waiting
        pass
    for process in alive.values():
        log.info("worker process %d did not stop within %g s of SIGTERM; killing it", process.pid,
                 STOP_GRACE_S)
        process.kill()
    while alive:
        for sentinel in wait_for_ready(list(alive)):
            del alive[sentinel]


# -- dask.distributed ---------------------------------------------------------------------------------------

def _import_distributed() -> None:
    try:
        import distributed  # noqa: F401
    except ImportError:
        raise ParameterError("executor", "needs dask.distributed: pip install 'dask[distributed]'", value="dask") \
            from None


def _connect(scheduler: str):
    """A ``distributed.Client`` of the scheduler at ``scheduler``, or a ParameterError naming the address.

    It waits for the scheduler as long as dask's ``distributed.comm.timeouts.connect`` says (30 s unless
    configured, e.g. ``DASK_DISTRIBUTED__COMM__TIMEOUTS__CONNECT=5s``): a refused connection is retried.
    """
    from distributed import Client

    try:
        return Client(scheduler)
    except (OSError, ValueError) as exc:  # unreachable, or not an address (ValueError: no port, unknown scheme)
        raise ParameterError("scheduler", f"cannot reach a dask scheduler there ({exc})", value=scheduler) \
            from None


def scheduler_threads(scheduler: str) -> int:
    """How many tasks the cluster of the scheduler at ``scheduler`` runs at once (its workers' threads, now).

    Raises
    ------
    harness.errors.ParameterError
        Naming ``scheduler`` when it cannot be reached, or ``executor`` without dask.distributed.
    """
    _import_distributed()
    with _connect(scheduler) as client:
        return sum(client.nthreads().values())


def run_dask(fn: Callable[..., Any], items: Sequence[ItemT], *, workers: int = 1,
             scheduler: str | None = None, attempts: int = ATTEMPTS,
             **kwargs) -> Iterator[tuple[ItemT, Any]]:
    """Call ``fn(item, **kwargs)`` for every item on a dask.distributed cluster, one task per item.

    No more tasks are submitted than the cluster has threads, so that every task on a worker is running:
    a worker that dies then costs exactly the items it was running. Such an item's future fails with
    ``KilledWorker`` and is submitted again, up to ``attempts`` times.

    Parameters
    ----------
    fn
        A function the workers can import (``harness`` must be importable on every worker).
    items
        What to work on; each has a unique ``key``.
    workers
        Size of the ``LocalCluster`` started when ``scheduler`` is ``None``: single-threaded worker
        processes, each with a nanny that restarts it when it dies. Ignored with ``scheduler``.
    scheduler
        Address of a running dask scheduler (``tcp://host:8786``). Its workers must see the same paths as
        this process (a shared file system). Its own ``allowed-failures`` retries come first (the
        ``LocalCluster``'s is 0, so that every loss is counted here).
    attempts
        How many times an item may be lost with its worker before it is given up.
    **kwargs
        Passed to every call of ``fn``.

    Yields
    ------
    tuple
        ``(item, fn(item, **kwargs))`` as each item finishes.

    Raises
    ------
    WorkerLostError
        After every other item is finished, when some were given up.
    """
    _check(workers, attempts)
    _import_distributed()
    import dask
    from distributed import Client, KilledWorker, LocalCluster, as_completed

    with contextlib.ExitStack() as stack:
        if scheduler:
            client = stack.enter_context(_connect(scheduler))
        else:
            # The scheduler runs in this process and reads allowed-failures when it starts.
            with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
                cluster = stack.enter_context(LocalCluster(n_workers=workers, threads_per_worker=1,
                                                           processes=True, dashboard_address=":0"))
            client = stack.enter_context(Client(cluster))
        queue = deque(range(len(items)))
        running: dict[Any, int] = {}
        finished = as_completed()
        losses = _Losses(attempts)

        def top_up() -> None:
            threads = max(1, sum(client.nthreads().values()))
            while queue and len(running) < threads:
                index = queue.popleft()
                future = client.submit(fn, items[index], **kwargs, pure=False)
                running[future] = index
                finished.add(future)

        top_up()
        for future in finished:
            index = running.pop(future)
            try:
                result = future.result()
            except KilledWorker:
                if losses.charge(items[index], "its dask worker died while running it"):
                    queue.appendleft(index)
            else:
                # Released at once: a result still held by a worker that dies would be computed again.
                future.release()
                yield items[index], result
            top_up()
        losses.raise_if_any()
