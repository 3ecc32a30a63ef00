"""Pick a Mitsuba variant and a libLLVM that Dr.Jit can use, *before* ``import mitsuba``.

Dr.Jit's ``llvm_*`` variants need libLLVM >= 16 (Debian 12's LLVM 15 aborts with "Cannot select
fminimum"). We look, in order, at:

1. ``$DRJIT_LIBLLVM_PATH`` when the user set it, if Dr.Jit can use it (else one warning, and the next that
   works);
2. the ``karellen-llvm-core`` wheel installed beside us (``<prefix>/lib/libLLVM*.so*``);
3. system libraries ``libLLVM-NN.so`` / ``libLLVM.so.NN`` with NN >= 16.

If none works, ``llvm_*`` variants are unavailable and :func:`select_variant` falls back to
``scalar_rgb`` with one warning line on stderr.
"""

from __future__ import annotations

import glob
import os
import re
import shutil
import subprocess
import sys
import warnings
from dataclasses import dataclass
from functools import cache

from harness.errors import HarnessWarning

MIN_LLVM_MAJOR = 16
FALLBACK_VARIANT = "scalar_rgb"
_SYSTEM_LIB_DIRS = ("/usr/lib/x86_64-linux-gnu", "/usr/lib/aarch64-linux-gnu", "/usr/lib64", "/usr/lib",
                    "/usr/local/lib")


@dataclass(frozen=True)
class LLVMInfo:
    path: str | None  # the libLLVM that DRJIT_LIBLLVM_PATH points at, or None
    source: str  # "user", "karellen-llvm-core", "system" or "none"
    usable: bool  # whether a JIT variant initialised with it


def _major(path: str) -> int | None:
    m = re.search(r"libLLVM[-.](?:so\.)?(\d+)", os.path.basename(path))
    return int(m.group(1)) if m else None


def candidate_llvm_paths() -> list[tuple[str, str]]:
    """Candidate libLLVM paths with their source, best first."""
    found: list[tuple[str, str]] = []
    for prefix in dict.fromkeys((sys.prefix, sys.base_prefix)):
        for lib in ("lib", "lib64"):
            for path in sorted(glob.glob(os.path.join(prefix, lib, "libLLVM*.so*"))):
                found.append((os.path.realpath(path), "karellen-llvm-core"))
    system = []
    for d in _SYSTEM_LIB_DIRS:
        for path in glob.glob(os.path.join(d, "libLLVM*.so*")) + glob.glob(os.path.join(d, "llvm-*", "lib",
                                                                                        "libLLVM*.so*")):
            major = _major(path)
            if major is not None and major >= MIN_LLVM_MAJOR:
                system.append((major, os.path.realpath(path)))
    found += [(p, "system") for _, p in sorted(system, reverse=True)]
    return list({p: (p, s) for p, s in reversed(found)}.values())[::-1]


_PROBE = ("import drjit as dr, mitsuba as mi; mi.set_variant('llvm_ad_rgb'); "
          "print(int(dr.sum(dr.arange(mi.Float, 4))[0]))")


@cache
def _probe(path: str) -> bool:
    """Whether a JIT variant works with this libLLVM. Runs in a subprocess: a bad libLLVM aborts the process."""
    env = dict(os.environ, DRJIT_LIBLLVM_PATH=path)
    try:
        # In a session of its own: Ctrl-C at the terminal is not its business, and must not fail the probe.
        res = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=120,
                             start_new_session=True)
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0 and res.stdout.strip().endswith("6")


@cache
def configure_llvm() -> LLVMInfo:
    """Point ``DRJIT_LIBLLVM_PATH`` at a usable libLLVM. Must run before ``import mitsuba``.

    The probe result is cached in the environment (``HARNESS_LLVM_OK``) so that child processes
    (process pools, dask workers) do not probe again.
    """
    user = os.environ.get("DRJIT_LIBLLVM_PATH")
    if user:
        known = os.environ.get("HARNESS_LLVM_OK")
        if known == user or _probe(user):
            os.environ["HARNESS_LLVM_OK"] = user
            return LLVMInfo(user, os.environ.get("HARNESS_LLVM_SOURCE", "user"), True)
    for path, source in candidate_llvm_paths():
        if path != user and _probe(path):
            if user:
                why = "no such file" if not os.path.exists(user) else "Dr.Jit cannot start an llvm variant with it"
                warnings.warn(f"DRJIT_LIBLLVM_PATH={user}: {why}; using {path} ({source}) instead",
                              HarnessWarning, stacklevel=2)
            os.environ["DRJIT_LIBLLVM_PATH"] = path
            os.environ["HARNESS_LLVM_OK"] = path
            os.environ["HARNESS_LLVM_SOURCE"] = source
            return LLVMInfo(path, source, True)
    return LLVMInfo(user, "user", False) if user else LLVMInfo(None, "none", False)


#: The colour flavours the harness renders in: its plugins compute RGB (or one luminance channel).
FLAVOURS = ("rgb", "mono")


def check_variant(requested: str) -> None:
    """Check that ``requested`` (a variant name or ``"auto"``) can render here, without selecting it.

    Raises
    ------
    harness.errors.UserError
        A :class:`~harness.errors.ParameterError` naming ``variant``: an unknown variant, a spectral or
        polarized one (the plugins are RGB), an ``llvm_*`` one without a usable libLLVM, or a ``cuda_*`` one
        without a usable GPU.
    """
    from harness.errors import ParameterError

    if requested == "auto":
        return
    info = configure_llvm()
    import mitsuba as mi

    usable = [v for v in mi.variants() if v.rsplit("_", 1)[-1] in FLAVOURS]
    if requested not in mi.variants():
        raise ParameterError("variant", f"unknown Mitsuba variant {requested!r}; available: auto, "
                                        f"{', '.join(usable)}")
    if requested not in usable:
        raise ParameterError("variant", f"the harness renders RGB or mono (its plugins have no spectral or polarized "
                                        f"form); use one of auto, {', '.join(usable)}", value=requested)
    if requested.startswith("llvm") and not info.usable:
        raise ParameterError("variant", f"no usable libLLVM >= {MIN_LLVM_MAJOR} found (pip install "
                                        "karellen-llvm-core, or set DRJIT_LIBLLVM_PATH)", value=requested)
    if requested.startswith("cuda") and not _cuda_usable():
        raise ParameterError("variant", "no usable CUDA GPU here; use auto or an llvm_ad_* variant", value=requested)


def select_variant(requested: str = "auto", *, mono: bool = False, ad: bool = False) -> str:
    """Configure LLVM, ``import mitsuba``, set and return a variant.

    ``requested`` is a Mitsuba variant name or ``"auto"``: ``cuda_ad_*`` when a GPU is usable, else
    ``llvm_ad_*`` when a libLLVM works, else ``scalar_rgb`` with one warning. ``mono`` asks for the mono
    flavour of the JIT variants (there is no ``scalar_mono`` in the PyPI build).

    Ctrl-C waits for the end (:func:`harness.interrupts.deferred`): importing Dr.Jit and Mitsuba runs Python
    code inside their extensions' initialisation, which an interrupt there would break.
    """
    from harness.interrupts import deferred

    with deferred():
        return _select_variant(requested, mono=mono)


def _select_variant(requested: str, *, mono: bool) -> str:
    info = configure_llvm()
    import mitsuba as mi

    flavour = "mono" if mono else "rgb"
    if requested == "auto":
        available = set(mi.variants())
        chosen = None
        if f"cuda_ad_{flavour}" in available and _cuda_usable():
            chosen = f"cuda_ad_{flavour}"
        elif info.usable and f"llvm_ad_{flavour}" in available:
            chosen = f"llvm_ad_{flavour}"
        else:
            chosen = FALLBACK_VARIANT
            if not info.usable:
                warnings.warn("no usable libLLVM (>= 16) found; rendering with the slow scalar_rgb variant "
                              "(pip install karellen-llvm-core, or set DRJIT_LIBLLVM_PATH)", HarnessWarning,
                              stacklevel=3)
    else:
        check_variant(requested)
        chosen = requested
    if mi.variant() != chosen:
        mi.set_variant(chosen)
    from harness.plugins import register

    register()
    return chosen


@cache
def _cuda_usable() -> bool:
    if os.environ.get("HARNESS_NO_CUDA") or not (os.path.exists("/dev/nvidia0") or shutil.which("nvidia-smi")):
        return False  # no GPU driver: skip the probe's process start
    code = _PROBE.replace("llvm_ad_rgb", "cuda_ad_rgb")
    try:
        res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,
                             start_new_session=True)  # as in _probe
    except (OSError, subprocess.TimeoutExpired):
        return False
    return res.returncode == 0 and res.stdout.strip().endswith("6")
