"""Ctrl-C and SIGTERM: one ``KeyboardInterrupt``, raised where Python code can handle it.

Python raises ``KeyboardInterrupt`` in whatever Python code runs next after SIGINT. When that code is a
callback of native code (Dr.Jit tracing our plugins, Mitsuba constructing them, an extension module
initialising itself), the interrupt comes back wrapped in another exception (``RuntimeError:
drjit.custom(): …``, ``ImportError``, ``SystemError``) or, where the native code cannot pass an exception
on, the process aborts ("terminate called after throwing an instance of 'nanobind::python_error'").

:func:`handled` (the CLI's ``main`` runs inside it) replaces the handlers of SIGINT and SIGTERM:

- inside a :func:`deferred` block a signal is only recorded, and raised as ``KeyboardInterrupt`` when the
  outermost block ends; outside one, at once. Blocks wrap calls into Mitsuba and Dr.Jit of bounded length
  (importing them, loading a scene, one ``mi.render`` call);
- a second signal while the first is still deferred ends the process at once (:func:`exit_now`): whoever
  presses Ctrl-C twice wants out now. Once the CLI has unwound after a signal, the process is ending: further
  signals are ignored (:func:`ignore_further_signals`), so that Python's exit handlers (multiprocessing joining
  workers that are already stopping, releasing their semaphores) finish instead of dying by SIGINT;
- SIGTERM is handled like SIGINT; :func:`exit_status` tells them apart: 130 (128 + SIGINT) after Ctrl-C,
  143 (128 + SIGTERM) after SIGTERM.

Worker processes of :mod:`harness.executors` call :func:`install_worker` instead: SIGINT as above inside a
:func:`worker_task` block, ignored between tasks (stopping the pool is the driver's business, and an
exception there would end the worker with a traceback), and SIGTERM (the driver telling them to stop) ends
them at once with :func:`exit_now`.

Without :func:`handled` (a library caller, a notebook) Python's own handlers stay, and :func:`deferred`
only counts its depth.
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
from collections.abc import Iterator

from harness.atomic import discard_in_flight

#: Messages of the CLI after each signal.
_WORDS = {signal.SIGINT: "interrupted", signal.SIGTERM: "terminated"}

_depth = 0  # deferred blocks entered and not left
_in_task = False  # in a worker process: inside worker_task()
_pending: int | None = None  # a signal received inside a deferred block, not yet raised
_received: int | None = None  # the first signal received, for the exit status and the message


def interrupt_in(error: BaseException | None) -> KeyboardInterrupt | None:
    """The ``KeyboardInterrupt`` among ``error`` and its causes and contexts, if any."""
    seen = set()
    while error is not None and id(error) not in seen:
        if isinstance(error, KeyboardInterrupt):
            return error
        seen.add(id(error))
        error = error.__cause__ or error.__context__
    return None


def exit_status() -> int:
    """128 + the first signal received (130 for SIGINT, 143 for SIGTERM); 130 when none was (a
    ``KeyboardInterrupt`` raised by Python's own handler, or by a worker's item)."""
    return 128 + (_received or signal.SIGINT)


def describe() -> str:
    """``"interrupted"`` or ``"terminated"``: what the first signal received did."""
    return _WORDS[signal.Signals(_received or signal.SIGINT)]


def exit_now(status: int) -> None:
    """End this process at once with ``status``, removing the temporaries of atomic writes in progress
    first (:func:`harness.atomic.discard_in_flight`); no ``finally`` blocks, no exit handlers."""
    discard_in_flight()
    os._exit(status)


def _on_signal(signum: int, frame) -> None:
    global _pending, _received
    if _received is None:
        _received = signum
    if _depth == 0:
        raise KeyboardInterrupt
    if _pending is not None:
        print(f"harness: {describe()}", file=sys.stderr, flush=True)
        exit_now(exit_status())
    _pending = signum


def signal_received() -> bool:
    """Whether a signal reached :func:`handled`'s handlers (not merely a ``KeyboardInterrupt`` raised in code)."""
    return _received is not None


def ignore_further_signals() -> None:
    """Ignore SIGINT and SIGTERM from now on: the CLI, after a signal has unwound it, while the process exits."""
    for s in (signal.SIGINT, signal.SIGTERM):
        signal.signal(s, signal.SIG_IGN)


def _on_sigint_in_worker(signum: int, frame) -> None:
    if _in_task:
        _on_signal(signum, frame)


def _on_sigterm_in_worker(signum: int, frame) -> None:
    exit_now(128 + signum)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Inside the block a signal is recorded, and raised as ``KeyboardInterrupt`` when the outermost block
    ends (see the module docstring)."""
    global _depth, _pending
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
        if _depth == 0 and _pending is not None:
            _pending = None
            raise KeyboardInterrupt


@contextlib.contextmanager
def unwrapped() -> Iterator[None]:
    """Inside the block, an exception caused by an interrupt (one that an extension's Python callback
    raised: importing it, tracing) is raised as that interrupt."""
    try:
        yield
    except Exception as error:
        interrupt = interrupt_in(error)
        if interrupt is None:
            raise
        raise interrupt.with_traceback(None) from None


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """Handle SIGINT and SIGTERM as the module docstring says, inside the block (main thread only);
    the previous handlers are restored after it."""
    global _pending, _received
    _pending = _received = None
    previous = {s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


def install_worker() -> None:
    """In a worker process: SIGINT as in :func:`handled` inside :func:`worker_task`, ignored outside it;
    SIGTERM ends the process (:func:`exit_now`)."""
    signal.signal(signal.SIGINT, _on_sigint_in_worker)
    signal.signal(signal.SIGTERM, _on_sigterm_in_worker)


@contextlib.contextmanager
def worker_task() -> Iterator[None]:
    """In a worker process (:func:`install_worker`): a task, which Ctrl-C interrupts."""
    global _in_task
    _in_task = True
    try:
        yield
    finally:
        _in_task = False
