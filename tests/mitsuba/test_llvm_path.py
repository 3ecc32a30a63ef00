"""A ``DRJIT_LIBLLVM_PATH`` that Dr.Jit cannot use (no such file, or not libLLVM) is said so in one warning,
and the libLLVM that works (the karellen-llvm-core wheel's) is used instead of falling back to scalar_rgb.
In a subprocess: Dr.Jit reads the variable when it is imported."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
from environment_support import require_llvm

ROOT = Path(__file__).resolve().parents[2]
SHOW = ("import warnings; warnings.simplefilter('always')\n"
        "from harness.mitsuba.variant import configure_llvm, select_variant\n"
        "info = configure_llvm()\n"
        "print(info.usable, info.source, info.path, select_variant('auto'))\n")


@pytest.mark.parametrize("bad", ["/nonexistent/libLLVM.so.17", "not-llvm"], ids=["missing", "not-libllvm"])
def test_an_unusable_libllvm_path_is_one_warning_and_the_bundled_one_is_used(tmp_path, bad):
    require_llvm()
    if bad == "not-llvm":
        bad = str(tmp_path / "libLLVM.so.17")
        Path(bad).write_text("not a shared library\n")
    environment = {k: v for k, v in os.environ.items() if not k.startswith("HARNESS_LLVM")}
    environment.update(DRJIT_LIBLLVM_PATH=bad, PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-c", SHOW], env=environment, capture_output=True, text=True,
                          timeout=600)
    usable, source, path, variant = done.stdout.split()
    assert usable == "True" and path != bad and variant.startswith("llvm_"), done.stderr
    warning_lines = [line for line in done.stderr.splitlines() if "DRJIT_LIBLLVM_PATH" in line]
    assert len(warning_lines) == 1 and f"DRJIT_LIBLLVM_PATH={bad}: " in warning_lines[0]
    assert f"using {path} ({source}) instead" in warning_lines[0]


def test_doctor_with_an_unusable_libllvm_path_reports_the_bundled_one_it_uses():
    """doctor configures libLLVM before it imports Mitsuba (Dr.Jit reads the variable at import)."""
    import json

    require_llvm()
    environment = {k: v for k, v in os.environ.items() if not k.startswith("HARNESS_LLVM")}
    environment.update(DRJIT_LIBLLVM_PATH="/nonexistent/libLLVM.so.17", PYTHONPATH=str(ROOT))
    done = subprocess.run([sys.executable, "-m", "harness.cli", "doctor", "--json"], env=environment,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout)
    assert report["llvm_usable"] and report["variant"].startswith("llvm_")
