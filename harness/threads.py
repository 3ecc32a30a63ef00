"""Parallel numba stages (the rasterizer's, the metrics'): serial kernels over ranges of items, on Python threads.

Every parallel stage is a numba kernel ``kernel(start, stop, *args)`` compiled with ``nogil=True`` that
handles items ``start … stop − 1`` (vertices, faces, tiles or pixel rows) in a plain loop; :func:`run` splits the
items into chunks and runs them on :func:`thread_count` threads, the caller's among them. The chunks are handed
out in order to whichever thread is free, so that tiles or rows of unequal cost balance out; there are a few per
thread.

Why not numba's ``parallel=True``: its parallel-loop transform more than doubles every kernel's compile time,
which is what a user waits for on the first render after installing (a cold Phong render of the teapot: 40 s
with it, 13.1 s this way, on one core of these machines).

Why a kernel that hands arrays to inlined helpers per item is compiled with ``_nrt=False`` and gets its
scratch arrays from :func:`run` (a fresh set per chunk, made by the caller's ``scratch`` function): numba counts
references to every array an inlined helper receives, an atomic increment and decrement per array per item
(clipping a million faces: 130 ms with them, 31 ms without; the self-occlusion mask of a 1920x1080 render
0.69 s against 0.35 s), and a kernel that allocates nothing needs no reference counting; a kernel that
allocated its own scratch would need it, and a shell around it costs a second of compiling. The helpers such
kernels call are compiled with ``_nrt=False`` too; none of them allocates or returns a new array. FLIP's
kernels allocate a few rows per image row and keep the counting: per row it costs little (7 % of FLIP).

Every kernel and helper is compiled with ``error_model="numpy"``: a division by zero gives IEEE's inf or NaN,
which the code handles where it matters, as numba's parallel loops computed it, instead of Python's
ZeroDivisionError (and a test per division).
"""

from __future__ import annotations

import contextlib
import os
import threading
from collections.abc import Callable, Iterator
from concurrent.futures import ThreadPoolExecutor

#: Chunks per thread: enough to balance rows or tiles of unequal cost, few enough that handing them out
#: (tens of microseconds each) stays negligible.
_CHUNKS_PER_THREAD = 4
_pool: ThreadPoolExecutor | None = None
_pool_size = 0
_pool_lock = threading.Lock()
_limit: int | None = None


def available_threads() -> int:
    """The threads a stage may use at most: ``NUMBA_NUM_THREADS`` if set (as numba reads it), else one per core."""
    configured = os.environ.get("NUMBA_NUM_THREADS", "")
    if configured.strip().isdigit() and int(configured) >= 1:
        return int(configured)
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1


def thread_count() -> int:
    """The threads a stage uses now: :func:`available_threads`, or fewer inside :func:`limited`."""
    return _limit if _limit is not None else available_threads()


@contextlib.contextmanager
def limited(threads: int) -> Iterator[None]:
    """Run the stages on at most ``threads`` threads inside the block (e.g. one per process of a pool)."""
    global _limit
    before = _limit
    _limit = max(1, min(threads, available_threads()))
    try:
        yield
    finally:
        _limit = before


def _executor(workers: int) -> ThreadPoolExecutor:
    global _pool, _pool_size
    with _pool_lock:
        if _pool_size < workers:  # the old pool's idle threads end when it is collected
            _pool, _pool_size = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="harness-raster"), workers
        return _pool


def _own(scratch: Callable[[], tuple] | None) -> tuple:
    return () if scratch is None else (scratch(),)


def run(kernel: Callable[..., None], count: int, *args, grain: int = 1, first: int = 0,
        scratch: Callable[[], tuple] | None = None) -> None:
    """``kernel(start, stop, *args)`` over items ``first`` … ``first + count − 1``, in chunks of at least ``grain``
    items; with ``scratch``, ``kernel(start, stop, *args, scratch())``: each chunk gets arrays of its own.

    The chunks run on :func:`thread_count` threads (this one included) and are done, in any order, when this
    returns; a kernel's chunks must not write the same outputs. If a chunk fails or the calling thread is
    interrupted (Ctrl-C), the threads finish the chunk they are on and take no other; the error is raised here.
    """
    threads = thread_count()
    chunks = max(1, min(threads * _CHUNKS_PER_THREAD, count // max(grain, 1)))
    if threads == 1 or chunks == 1:
        if count > 0:
            kernel(first, first + count, *args, *_own(scratch))
        return
    bounds = [first + count * i // chunks for i in range(chunks + 1)]
    pending = iter(range(chunks))  # next() on it is atomic under the GIL: each chunk is taken once
    stopped = threading.Event()

    def work() -> None:
        try:
            for i in pending:
                if stopped.is_set():
                    return
                kernel(bounds[i], bounds[i + 1], *args, *_own(scratch))
        except BaseException:
            stopped.set()  # a failed chunk: no thread takes another
            raise

    helpers = [_executor(threads - 1).submit(work) for _ in range(min(threads, chunks) - 1)]
    try:
        work()
    finally:
        stopped.set()
        for helper in helpers:
            helper.result()
