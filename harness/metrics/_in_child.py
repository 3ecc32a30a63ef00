"""Long native calls run in a child process, so that Ctrl-C and SIGTERM take effect at once.

Python runs a signal handler only between two bytecodes of the main thread, and FLIP's native evaluation holds
the main thread and the GIL for as long as it runs (tens of seconds for a 2048x2048 pair, so a thread does not
help). :func:`call` runs such a function in a child process instead: meanwhile the main thread waits on a pipe,
a wait that a signal interrupts at once. On any exception there (the ``KeyboardInterrupt`` of a signal
included) the child is killed: it writes no file, so nothing is lost but the call.

The child is started at the first call and serves the calls after it (starting Python and NumPy costs about
0.4 s, more than FLIP takes on the small images of a sweep). It runs in its own session, so that a Ctrl-C at
the terminal reaches only this process, which ends it; it ends itself when this process closes the pipe
(exits). Its standard error is ours, as the function's warnings would be in-process.
"""

from __future__ import annotations

import atexit
import contextlib
import os
import pickle
import select
import subprocess
import sys
import threading
from collections.abc import Callable
from typing import Any

# The child: the parent's sys.path first (so that the function is imported from where the parent would import
# it), then one reply per request until the pipe closes. Replies go through a copy of the original standard
# output; what the functions print is sent to standard error instead, away from the replies.
_SERVE = """
import os, pickle, sys
requests, replies = sys.stdin.buffer, os.fdopen(os.dup(1), "wb")
os.dup2(2, 1)
sys.path[:] = pickle.load(requests)
while True:
    try:
        function, args, kwargs = pickle.load(requests)
    except EOFError:
        break
    try:
        reply = (True, function(*args, **kwargs))
    except Exception as error:
        reply = (False, error)
    try:
        pickle.dump(reply, replies, protocol=pickle.HIGHEST_PROTOCOL)
        replies.flush()
    except BrokenPipeError:  # the parent is gone
        break
"""


class _Child:
    def __init__(self) -> None:
        self._process: subprocess.Popen | None = None
        self._owner = 0  # the pid that started the child: a forked copy of this process must start its own
        self._lock = threading.Lock()  # one request at a time on the pipe
        atexit.register(self.stop)

    def call(self, function: Callable[..., Any], args: tuple, kwargs: dict) -> Any:
        with self._lock:
            if self._process is None or self._owner != os.getpid():
                self._start()
            try:
                pickle.dump((function, args, kwargs), self._process.stdin, protocol=pickle.HIGHEST_PROTOCOL)
                self._process.stdin.flush()
                _wait_readable(self._process.stdout)
                ok, value = pickle.load(self._process.stdout)
            except (EOFError, BrokenPipeError, pickle.UnpicklingError):
                status = self._process.wait()
                self.stop()
                ended = f"was killed by signal {-status}" if status < 0 else f"exited with status {status}"
                raise RuntimeError(f"{function.__module__}.{function.__qualname__}: its process {ended} before "
                                   "it answered") from None
            except BaseException:  # a signal (KeyboardInterrupt) or any other failure mid-request
                self.stop()
                raise
        if not ok:
            raise value
        return value

    def _start(self) -> None:
        # -I: what the child imports before it takes our sys.path comes from the standard library, not from the
        # current directory.
        self._process = subprocess.Popen([sys.executable, "-I", "-c", _SERVE], stdin=subprocess.PIPE,
                                         stdout=subprocess.PIPE, start_new_session=True)
        self._owner = os.getpid()
        pickle.dump(sys.path, self._process.stdin)

    def stop(self) -> None:
        """Kill the child, if any, and reap it (it has nothing to save)."""
        if self._process is not None and self._owner == os.getpid():
            self._process.kill()
            self._process.wait()
            for pipe in (self._process.stdin, self._process.stdout):
                with contextlib.suppress(OSError):  # a request cut short: its rest cannot be flushed
                    pipe.close()
        self._process = None


def _wait_readable(pipe) -> None:
    """Wait until the child's reply begins, waking every :data:`POLL_S` to let Python run a signal's handler.

    A signal interrupts a blocking read only in the thread the kernel delivers it to, which may be any of the
    process's threads (numba's, a timer's): the main thread, blocked in a read, would see a Ctrl-C only when
    the reply came (a test waited the whole minute of its call)."""
    while not select.select([pipe], [], [], POLL_S)[0]:
        pass


#: How often the wait for a reply lets signal handlers run: well within the second an interrupt may take.
POLL_S = 0.05

_child = _Child()


def call(function: Callable[..., Any], *args: Any, **kwargs: Any) -> Any:
    """``function(*args, **kwargs)`` in the child process (module docstring): its result or its exception.

    ``function`` is pickled by name, so it must be importable (a module-level function); the arguments and the
    result are pickled too.

    Raises
    ------
    RuntimeError
        When the child dies before it answers (a crash in native code: the call would have ended this process).
    """
    return _child.call(function, args, kwargs)
