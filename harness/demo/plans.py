"""The demo's render-plan stage: what the minimal plan (only what a scene requires) saves against the full one."""

from __future__ import annotations

from harness.demo.stages import Stages
from harness.vocabulary import TERMS


def run_plans(scenes: list[str], stages: Stages) -> dict:
    from harness.bench.plans import bench_plans

    advance = stages.stage("render plans (minimal vs full)", 1)
    # 320×240 so that the render, not the call overhead, is what the two plans differ in.
    result = bench_plans(scenes, repeats=5, backends=("mitsuba", "raster"), resolution=(320, 240))
    advance()
    return result


def plans_section(bench: dict) -> dict:
    rows = []
    for name, backends in bench["scenes"].items():
        for backend, b in backends.items():
            plan = b["plan"]
            terms = ",".join(t for t in TERMS if plan.get(t))
            rows.append([name, backend, "mono" if plan.get("mono") else "rgb", terms,
                         len(plan.get("shadow_lights") or ()), b["full_s"] * 1e3, b["minimal_s"] * 1e3, b["ratio"]])
    means = ", ".join(f"{k} {v:.2f}" for k, v in bench["ratios"].items())
    return {
        "id": "render-plans", "title": "Render plans: model only what a scene requires",
        "text": ("From each scene the planner derives what can change a pixel: mono when every colour is grey, "
                 "no term whose coefficient is zero, shadow rays only where an occluder can block a light, one "
                 "sample at the pixel centre. The minimal plan's image equals the full one (tests), and here is "
                 f"what it saves, median of {bench['repeats']} renders at {bench['resolution'][0]}×"
                 f"{bench['resolution'][1]} (geometric mean of minimal/full: {means}). The rasterizer has no "
                 "mono or per-term switch, so only lights and shadow rays change there."),
        "tables": [{"title": "minimal plan per scene and backend",
                    "columns": ["scene", "backend", "colour", "terms", "shadowed lights", "full ms", "minimal ms",
                                "minimal / full"], "rows": rows}],
    }
