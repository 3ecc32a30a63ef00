"""``harness bench plans``: the time each scene's minimal render plan saves against modelling everything."""

from __future__ import annotations

import statistics
import time
from collections.abc import Iterable
from pathlib import Path

import numpy as np

from harness.plan import derive_plan
from harness.scene import model as m
from harness.scene.catalog import with_size
from harness.vocabulary import BACKENDS


def bench_plans(scenes: Iterable[str | Path | m.Scene], *, repeats: int = 5,
                backends: Iterable[str] = BACKENDS, resolution: tuple[int, int] | None = None,
                variant: str = "auto") -> dict:
    """Time each scene's minimal plan against the full plan, in one process.

    Per scene and backend: one warm-up render of each plan (compiles the kernels), then ``repeats``
    renders of each, alternating, so that drift hits both alike. Times are medians: Mitsuba's
    ``render_s`` (the render and the read-back, not building the scene) and its whole ``render_scene``
    call (``wall``); the rasterizer's ``total``.

    Parameters
    ----------
    scenes
        Scene files or loaded scenes.
    repeats
        Timed renders per plan, >= 1.
    backends
        Out of ``("mitsuba", "raster")``.
    resolution
        ``(width, height)`` to render at instead of each scene's own.
    variant
        Mitsuba variant for the full plan (``"auto"``: the best; the minimal plan takes its mono flavour).

    Returns
    -------
    dict
        ``repeats``, ``resolution``, ``scenes``: ``{name: {backend: {"plan": the minimal plan's dict,
        "full_s", "minimal_s", "ratio" (minimal / full), and for Mitsuba "variants" (full, minimal),
        "full_wall_s", "minimal_wall_s", "wall_ratio"}}}``, and ``ratios``: per backend the geometric
        mean of the scenes' ratios.
    """
    from harness.scene import load_scene

    backends = tuple(backends)
    for backend in backends:
        if backend not in BACKENDS:
            raise ValueError(f"backends: each must be one of {BACKENDS}, got {backend!r}")
    if repeats < 1:
        raise ValueError(f"repeats: must be at least 1, got {repeats}")
    loaded = [s if isinstance(s, m.Scene) else load_scene(s) for s in scenes]
    if not loaded:
        raise ValueError("scenes: give at least one scene")
    names = [s.name for s in loaded]
    if len(set(names)) != len(names):
        raise ValueError(f"scenes: each needs its own name (the results are keyed by it), got {names}")
    if resolution is not None:
        loaded = [with_size(s, resolution) for s in loaded]

    def mitsuba(scene: m.Scene, plan: str):
        from harness.mitsuba.render import render_scene

        start = time.perf_counter()
        result = render_scene(scene, plan=plan, variant=variant)
        return result.render_s, time.perf_counter() - start, result.variant

    def raster(scene: m.Scene, plan: str):
        from harness.raster import render

        return render(scene, plan=plan).timings["total"], None, None

    out: dict = {"repeats": repeats, "resolution": list(resolution) if resolution else None, "scenes": {}}
    ratios: dict[str, list[float]] = {b: [] for b in backends}
    for scene in loaded:
        entry = out["scenes"].setdefault(scene.name, {})
        for backend in backends:
            run = mitsuba if backend == "mitsuba" else raster
            samples = {"full": [], "minimal": []}
            variants = {plan: run(scene, plan)[2] for plan in samples}  # warm-up
            for _ in range(repeats):
                for plan in samples:
                    samples[plan].append(run(scene, plan))
            rec = {"plan": derive_plan(scene, backend).to_dict()}
            for plan, times in samples.items():
                rec[f"{plan}_s"] = statistics.median(t[0] for t in times)
            rec["ratio"] = rec["minimal_s"] / rec["full_s"]
            if backend == "mitsuba":
                rec["variants"] = variants
                for plan, times in samples.items():
                    rec[f"{plan}_wall_s"] = statistics.median(t[1] for t in times)
                rec["wall_ratio"] = rec["minimal_wall_s"] / rec["full_wall_s"]
            ratios[backend].append(rec["ratio"])
            entry[backend] = rec
    out["ratios"] = {b: float(np.exp(np.mean(np.log(r)))) for b, r in ratios.items()}
    return out
