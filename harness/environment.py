"""What a result was produced with: package versions, the machine and the LLVM that Dr.Jit loads.

One record for reference-set manifests, the demo's report and ``harness doctor``, so that they name the
same things the same way.
"""

from __future__ import annotations

import os
import platform


def versions() -> dict[str, str]:
    """The versions of the harness and of the packages its numbers depend on."""
    import drjit
    import mitsuba
    import numba
    import numpy

    from harness import __version__

    return {"harness": __version__, "mitsuba": mitsuba.__version__, "drjit": drjit.__version__,
            "numba": numba.__version__, "numpy": numpy.__version__, "python": platform.python_version()}


def environment(variant: str | None = None) -> dict[str, str | int]:
    """:func:`versions`, the CPU and its core count, the LLVM library and how it was found, and ``variant``
    (the Mitsuba variant used) where given. Every value is a scalar, as reports require."""
    from harness.mitsuba.variant import configure_llvm

    llvm = configure_llvm()
    record: dict[str, str | int] = {**versions(), "cpu": platform.processor() or platform.machine(),
                                    "cores": os.cpu_count() or 1, "llvm": llvm.path or "none",
                                    "llvm_source": llvm.source}
    if variant is not None:
        record["variant"] = variant
    return record
