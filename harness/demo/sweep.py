"""The demo's sweep stage: the quick speed/accuracy sweep, its cheapest configurations under two budgets."""

from __future__ import annotations

import copy
from pathlib import Path

from harness.demo._folder import relative
from harness.demo.stages import Stages

#: The demo's short sweep: the quick preset on the two scenes the README discusses, and two error budgets.
SWEEP_SCENES = ("specular_sphere", "teapot")
SWEEP_BUDGETS = (("flip", 0.05), ("rmse", 0.005))


def run_short_sweep(out: Path, scenes_dir: Path, stages: Stages) -> dict:
    from harness.sweep.output import analyse, write_outputs
    from harness.sweep.run import run_sweep

    advance = stages.stage("speed/accuracy sweep (quick)", 1)

    def progress(event, info):
        if event == "plan":
            advance.resize(info["total"])
        else:
            advance()

    folder = out / "sweep"
    model = run_sweep([scenes_dir / f"{name}.toml" for name in SWEEP_SCENES], folder, preset_name="quick",
                      progress=progress)
    budgets = {}
    for metric, limit in SWEEP_BUDGETS:
        # analyse() fills in the model it is given: each budget gets its own copy.
        budgets[f"{metric}={limit:g}"] = analyse(copy.deepcopy(model), budgets=[(metric, limit)])["budget"]
    analysed = analyse(model)
    write_outputs(folder, analysed)
    return {"model": analysed, "budgets": budgets}


def sweep_section(out: Path, sweep: dict) -> dict:
    model = sweep["model"]
    text = [("Every knob that buys accuracy with time, measured in one process (median of repeated renders after "
             "a warm-up, on one thread, CPU time) against the exact analytic surface at pixel centres "
             f"(preset {model['preset']}). Lines on the plots mark the Pareto front.")]
    for scene in model["scenes"]:
        text.append(f"{scene['name']}: " + " ".join(scene["summary"][:4]))
    rows = []
    for budget, entries in sweep["budgets"].items():
        for e in entries:
            errors = ", ".join(f"{k} {v:.3g}" for k, v in (e.get("errors") or {}).items()) or None
            rows.append([budget, e["scene"], e["family"], e.get("label") or "none under budget",
                         None if e.get("seconds") is None else e["seconds"] * 1e3, e.get("time_ratio"), errors])
    return {
        "id": "speed-accuracy", "title": "Speed against accuracy",
        "text": "\n\n".join(text),
        "figures": [{"png": relative(Path(scene["plot"]), out), "caption": f"{scene['name']}: error against time"}
                    for scene in model["scenes"]],
        "tables": [{"title": "Cheapest configuration under an error budget (mask all)",
                    "columns": ["budget", "scene", "reference", "config", "ms", "x baseline", "error"],
                    "rows": rows}],
    }
