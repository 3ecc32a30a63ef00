"""``harness`` in a subprocess, as a user's shell runs it: in a session (process group) of its own, so that a
test can send Ctrl-C to the whole foreground group as a terminal does, and always ended before the test ends."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def start(*args, stdout=subprocess.PIPE) -> subprocess.Popen:
    """``harness ARGS`` started from the repository's root with this checkout's code, stderr captured (text)."""
    return subprocess.Popen([sys.executable, "-m", "harness.cli", *map(str, args)], cwd=ROOT,
                            env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=stdout, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def finish(run: subprocess.Popen, timeout: float, failure: str) -> tuple[str | None, str]:
    """``(stdout, stderr)`` once ``run`` has exited within ``timeout`` seconds; else its group is killed (it
    does not outlive the test) and the test fails with ``failure``."""
    try:
        return run.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(run.pid, signal.SIGKILL)
        run.communicate()
        pytest.fail(failure)
