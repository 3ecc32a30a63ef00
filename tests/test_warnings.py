"""Warnings reach the user as one line: a library issues :class:`HarnessWarning`, the command line and
worker processes show it as ``harness: warning: …`` on stderr, without a source location."""

from __future__ import annotations

import os
import subprocess
import sys
import warnings
from pathlib import Path

from harness.errors import HarnessWarning, one_line_warnings

ROOT = Path(__file__).resolve().parent.parent


def test_harness_warning_is_one_line_and_other_warnings_go_to_the_previous_display(capsys):
    passed_on = []
    with warnings.catch_warnings():
        warnings.simplefilter("always")
        warnings.showwarning = one_line_warnings(lambda message, *rest: passed_on.append(str(message)))
        warnings.warn("a slow fallback", HarnessWarning, stacklevel=1)
        warnings.warn("something else", UserWarning, stacklevel=1)
    assert capsys.readouterr().err == "harness: warning: a slow fallback\n"
    assert passed_on == ["something else"]


#: ``harness doctor --json`` on a machine without a usable libLLVM: none of the candidates (the bundled wheel's
#: included) is found, and the user's path does not exist.
WITHOUT_LLVM = ("import sys\n"
                "from harness.mitsuba import variant\n"
                "variant.candidate_llvm_paths = lambda: []\n"
                "from harness.cli import main\n"
                "sys.exit(main(['doctor', '--json']))\n")


def test_command_line_shows_the_no_llvm_fallback_as_one_line():
    # Dr.Jit's llvm variants are unusable: "auto" falls back to scalar_rgb.
    env = {k: v for k, v in os.environ.items() if not k.startswith(("HARNESS_LLVM", "DRJIT_LIBLLVM"))}
    env.update(DRJIT_LIBLLVM_PATH="/nonexistent/libLLVM.so", PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", WITHOUT_LLVM], cwd=ROOT, env=env, capture_output=True, text=True,
                          timeout=300)
    assert done.returncode == 0, done.stderr
    ours = [line for line in done.stderr.splitlines() if line.startswith("harness")]
    assert ours == ["harness: warning: no usable libLLVM (>= 16) found; rendering with the slow scalar_rgb "
                    "variant (pip install karellen-llvm-core, or set DRJIT_LIBLLVM_PATH)"]
    assert "HarnessWarning" not in done.stderr and "warnings.warn" not in done.stderr  # no source location
    assert '"variant": "scalar_rgb"' in done.stdout
