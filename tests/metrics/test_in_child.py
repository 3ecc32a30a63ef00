"""Native calls in a child process (harness.metrics._in_child): the same result as in this process, the
function's exception as itself, a crash as an error here, and an interrupt that ends the call and the child."""

from __future__ import annotations

import os
import signal
import threading
import time

import flip_evaluator
import numpy as np
import psutil
import pytest

from harness.metrics import _in_child

#: When the interrupt comes in the test of interrupts: long after the child started (the call before), long
#: before the call it interrupts would end.
INTERRUPT_AFTER_S = 0.5
CALL_S = 60.0


def test_flip_in_the_child_is_flip_in_this_process_bit_for_bit():
    rng = np.random.default_rng(26)
    reference, test = (rng.random((64, 48, 3), dtype=np.float32) for _ in range(2))
    options = {"applyMagma": False, "computeMeanError": False}
    in_child, _, _ = _in_child.call(flip_evaluator.evaluate, reference, test, "HDR", **options)
    here, _, _ = flip_evaluator.evaluate(reference, test, "HDR", **options)
    assert in_child.tobytes() == here.tobytes()


def test_an_exception_of_the_function_is_raised_as_itself():
    with pytest.raises(ValueError, match="invalid literal"):
        _in_child.call(int, "not a number")


def test_a_child_that_dies_is_an_error_and_the_next_call_has_a_new_child():
    first = _in_child.call(os.getpid)
    with pytest.raises(RuntimeError, match="exited with status 3 before it answered"):
        _in_child.call(os._exit, 3)
    assert _in_child.call(os.getpid) not in (first, os.getpid())


def test_an_interrupt_during_a_call_ends_the_call_and_kills_the_child():
    child = _in_child.call(os.getpid)
    # Delivered to another thread than the waiting one (a Ctrl-C may land in any of the process's threads):
    # Python's own handler runs in the main thread only once that thread runs Python code again.
    timer = threading.Timer(INTERRUPT_AFTER_S, lambda: signal.pthread_kill(threading.get_ident(), signal.SIGINT))
    timer.start()
    start = time.monotonic()
    with pytest.raises(KeyboardInterrupt):
        _in_child.call(time.sleep, CALL_S)
    # Not a timing benchmark: the call must end near the signal, not when the child's minute is over.
    assert time.monotonic() - start < CALL_S / 10
    assert not psutil.pid_exists(child)
