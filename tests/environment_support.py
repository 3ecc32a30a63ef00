"""What a test needs from the machine, and how many examples a property-based test draws.

A test that needs libLLVM (Dr.Jit's ``llvm_*`` variants), a headless browser or an OpenGL context (EGL) calls
:func:`require_llvm`, :func:`require_browser` or :func:`require_egl`. Locally a missing one skips the test with
its reason; in CI (``CI=true``, which ``.ci/run`` runs under, or ``HARNESS_STRICT=1``) it *fails* the test, so
that a machine without them can never turn the suite green by skipping.

Property-based tests run under the Hypothesis profile ``ci`` (derandomized: the same examples on every clone
and machine, no example database) unless ``HYPOTHESIS_PROFILE=fuzz`` (``make fuzz``: random seeds, the
database on, :data:`FUZZ_FACTOR` times the examples). Counterexamples found by fuzzing are pinned in the test
with ``@example``, so that ``make test`` replays them forever.
"""

from __future__ import annotations

import functools
import os
import subprocess
import sys

import pytest

STRICT = os.environ.get("CI", "").lower() in {"1", "true", "yes"} or os.environ.get("HARNESS_STRICT") == "1"
FUZZING = os.environ.get("HYPOTHESIS_PROFILE") == "fuzz"
#: How many more examples each property-based test draws under ``make fuzz`` than under ``make test``.
FUZZ_FACTOR = 50


def require(missing: str | None) -> None:
    """Skip (locally) or fail (in CI) the calling test when ``missing`` names something the test needs."""
    if missing is None:
        return
    if STRICT:
        pytest.fail(f"{missing} (CI=true: a missing requirement fails instead of skipping)", pytrace=False)
    pytest.skip(missing)


def llvm_missing() -> str | None:
    """Why Dr.Jit's ``llvm_*`` variants cannot run here, or ``None`` when they can."""
    from harness.mitsuba.variant import configure_llvm

    return None if configure_llvm().usable else "no usable libLLVM for Dr.Jit's llvm variants"


def require_llvm() -> None:
    require(llvm_missing())


@functools.lru_cache(maxsize=1)
def egl_missing() -> str | None:
    """Why no OpenGL 4.5 context can be created through EGL here (moderngl, libEGL, Mesa), or None.

    Probed in a subprocess: a broken driver may abort the process that tries.
    """
    probe = "import moderngl; moderngl.create_standalone_context(backend='egl', require=450).release()"
    try:
        done = subprocess.run([sys.executable, "-c", probe], capture_output=True, text=True, timeout=60)
    except subprocess.TimeoutExpired:
        return "creating an EGL OpenGL context timed out"
    if done.returncode == 0:
        return None
    lines = done.stderr.strip().splitlines()
    return f"no OpenGL 4.5 context through EGL (moderngl, libegl1, libgl1-mesa-dri): {lines[-1] if lines else ''}"


def require_egl() -> None:
    require(egl_missing())


def require_browser() -> None:
    from harness.report.screenshot import chromium_missing

    missing = chromium_missing()
    require(None if missing is None else f"no headless browser: {missing}")


def examples(count: int) -> int:
    """``max_examples`` for a property-based test: ``count`` in CI, :data:`FUZZ_FACTOR` × ``count`` when fuzzing."""
    return count * FUZZ_FACTOR if FUZZING else count
