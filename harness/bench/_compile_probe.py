"""The harness's numba kernels compiled in one process, with their seconds, for ``harness bench startup --cold``.

``python -m harness.bench._compile_probe REPORT.json -m MODULE [ARG …]`` (or ``-c CODE``) runs that as ``python``
would and then writes to REPORT.json ``{"exit_code": …, "kernels": [{"kernel", "seconds", "self_seconds",
"signatures"}, …]}``: each kernel of a ``harness`` module that numba compiled meanwhile (a kernel loaded from numba's
cache compiles nothing and is not listed), slowest first. ``seconds`` includes the kernels it called that compiled
with it, ``self_seconds`` does not (so they add up to the process's compile time); both sum over ``signatures``.
The events are numba's own ("numba:compile", fired on each cache miss), so the timing is the compiler's, and the
run is what it would be without the probe.
"""

from __future__ import annotations

import json
import runpy
import sys
import threading
import time
from collections import defaultdict

from numba.core import event as numba_event


class _CompileTimes(numba_event.Listener):
    """A listener on "numba:compile": inclusive and self seconds per harness kernel, per thread's nesting (a kernel
    that calls another compiles it inside its own compilation)."""

    def __init__(self):
        super().__init__()
        self.seconds: dict[str, float] = defaultdict(float)
        self.self_seconds: dict[str, float] = defaultdict(float)
        self.signatures: dict[str, int] = defaultdict(int)
        self._local = threading.local()

    def _stack(self) -> list:
        if not hasattr(self._local, "stack"):
            self._local.stack = []
        return self._local.stack

    @staticmethod
    def _kernel(event) -> str | None:
        function = event.data["dispatcher"].py_func
        return f"{function.__module__}.{function.__qualname__}" if function.__module__.startswith("harness.") \
            else None  # numba's own and other libraries' kernels count in the harness kernel that compiles them

    def on_start(self, event) -> None:
        if kernel := self._kernel(event):
            self._stack().append([kernel, time.perf_counter(), 0.0])  # name, start, seconds of nested kernels

    def on_end(self, event) -> None:
        if self._kernel(event) is None:
            return
        stack = self._stack()
        kernel, start, nested = stack.pop()
        elapsed = time.perf_counter() - start
        self.seconds[kernel] += elapsed
        self.self_seconds[kernel] += elapsed - nested
        self.signatures[kernel] += 1
        if stack:
            stack[-1][2] += elapsed

    def report(self) -> list[dict]:
        rows = [{"kernel": k, "seconds": s, "self_seconds": self.self_seconds[k], "signatures": self.signatures[k]}
                for k, s in self.seconds.items()]
        return sorted(rows, key=lambda row: -row["seconds"])


def main(argv: list[str]) -> int:
    report, how, target, *args = argv
    times = _CompileTimes()
    code = 0
    with numba_event.install_listener("numba:compile", times):
        try:
            if how == "-m":
                sys.argv = [target, *args]
                runpy.run_module(target, run_name="__main__", alter_sys=True)
            else:
                sys.argv = ["-c", *args]
                exec(compile(target, "<string>", "exec"), {"__name__": "__main__"})
        except SystemExit as stop:
            code = stop.code if isinstance(stop.code, int) else 0 if stop.code is None else 1
    with open(report, "w") as out:
        json.dump({"exit_code": code, "kernels": times.report()}, out)
    return code


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
