"""The one way a benchmark times a render: a warm-up (compilation, caches), then the median of repeats."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable


def time_renders(render: Callable[[], None], repeats: int) -> dict:
    start = time.perf_counter()
    render()
    compile_s = time.perf_counter() - start
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        render()
        samples.append(time.perf_counter() - start)
    return {"median_s": statistics.median(samples), "min_s": min(samples), "compile_s": compile_s,
            "repeats": repeats}
