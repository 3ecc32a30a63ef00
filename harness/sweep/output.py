"""From measured records to the sweep's files: ``sweep.json``, ``sweep.csv``, ``summary.txt`` and one
``<scene>/pareto.png`` per scene (log-log error against time, Pareto front marked)."""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from harness.atomic import atomic_path
from harness.figures import figure, save_figure
from harness.jsonio import write_json
from harness.paths import safe_name
from harness.sweep import CLOCKS, FAMILIES, MASKS, METRICS
from harness.sweep.analysis import (
    cheapest_under_budget,
    error_of,
    front_records,
    path_sentences,
    shading_sentences,
)

CONFIG_COLUMNS = ("backend", "shading", "tessellation", "scale", "ssaa", "interp", "dtype", "spp", "variant")
TIME_STATS = ("median_s", "min_s", "first_s")
TIME_COLUMNS = ("seconds", "time_ratio", "compile_s", "repeats")


def check_selection(metric: str, mask: str) -> None:
    if metric not in METRICS:
        raise ValueError(f"metric: must be one of {METRICS}, got {metric!r}")
    if mask not in MASKS:
        raise ValueError(f"mask: must be one of {MASKS}, got {mask!r}")


def analyse(model: dict, *, metric: str = "rmse", mask: str = "all", clock: str = "cpu",
            budgets: Sequence[tuple[str, float]] = ()) -> dict:
    """Add to :func:`harness.sweep.run.run_sweep`'s result what the numbers say.

    ``clock`` picks the time every comparison uses: ``"cpu"`` (CPU time of the rendering thread; needs
    the sweep run on one thread, where it is immune to other processes on the machine) or ``"wall"``.
    Per record ``seconds`` (its median time by that clock) and ``time_ratio`` (over the baseline's median
    in the same run); per scene
    ``pareto`` (family -> keys on the front of time against ``metric`` on ``mask``, fastest first) and
    ``summary`` (sentences); with ``budgets`` (``(metric, limit)`` pairs) a top-level ``budget`` list: per
    scene and family the cheapest config meeting every limit on ``mask``, or ``config: None``. Fronts,
    sentences and budgets consider the configs at the scene's own resolution only (``scale == 1``).
    """
    check_selection(metric, mask)
    for name, _ in budgets:
        check_selection(name, mask)
    if clock not in CLOCKS:
        raise ValueError(f"clock: must be one of {CLOCKS}, got {clock!r}")
    threaded = sorted({r["threads"] for s in model["scenes"] for r in s["records"] if r["threads"] != 1},
                      key=str)
    if clock == "cpu" and threaded:
        raise ValueError(f"clock: 'cpu' times the rendering thread only, but records were measured on "
                         f"{threaded[0] or 'all'} threads; use clock='wall' or sweep with threads=1")
    model["selection"] = {"metric": metric, "mask": mask, "clock": clock}
    answers = []
    for scene in model["scenes"]:
        for record in scene["records"]:
            record["seconds"] = record[clock]["median_s"]
            base = scene["baselines"].get(record["run_id"], {}).get(clock)
            record["time_ratio"] = record["seconds"] / base if base else None
        # Another resolution is another image, compared with its own reference: no answer to "how should
        # this image be rendered", so fronts, sentences and budgets leave it out (path_sentences groups by
        # resolution itself).
        same_image = [r for r in scene["records"] if r["config"]["scale"] == 1]
        families = {f: [r for r in same_image if r["family"] == f] for f in FAMILIES}
        scene["pareto"] = {f: [r["key"] for r in front_records(rs, metric, mask)]
                           for f, rs in families.items() if rs}
        scene["summary"] = (shading_sentences(same_image, metric, mask)
                            + path_sentences(scene["records"], model["path_reference_spp"], metric, mask))
        for family, rs in families.items():
            if budgets and rs:
                best = cheapest_under_budget(rs, budgets, mask)
                answers.append({
                    "scene": scene["name"], "family": family, "mask": mask, "budget": dict(budgets),
                    "config": None if best is None else best["key"],
                    "label": None if best is None else best["label"],
                    "seconds": None if best is None else best["seconds"], "clock": clock,
                    "time_ratio": None if best is None else best["time_ratio"],
                    "errors": None if best is None else {m: error_of(best, m, mask) for m, _ in budgets}})
    if budgets:
        model["budget"] = answers
    return model


def write_outputs(out: str | Path, model: dict) -> list[Path]:
    """Write the sweep's files for a model that :func:`analyse` has filled in; returns their paths.

    Each scene of ``model`` gets its plot's path (``plot``, as made from ``out``); ``sweep.json`` names the plot
    and the scene file (``file``) relative to ``out``.
    """
    out = Path(out)
    written = [out / "sweep.json", out / "sweep.csv", out / "summary.txt"]
    for scene in model["scenes"]:
        path = out / safe_name(scene["name"]) / "pareto.png"
        path.parent.mkdir(parents=True, exist_ok=True)
        plot_pareto(path, scene, metric=model["selection"]["metric"], mask=model["selection"]["mask"],
                    clock=model["selection"]["clock"])
        scene["plot"] = str(path)
        written.append(path)

    def relative(path) -> str:
        return os.path.relpath(Path(path).resolve(), out.resolve())

    saved = {**model, "scenes": [{**scene, "plot": relative(scene["plot"]),
                                  **({"file": relative(scene["file"])} if scene.get("file") else {})}
                                 for scene in model["scenes"]]}
    write_json(out / "sweep.json", saved, sort_keys=False)
    with atomic_path(out / "sweep.csv") as temporary:
        temporary.write_text(csv_text(model))
    with atomic_path(out / "summary.txt") as temporary:
        temporary.write_text(summary_text(model))
    return written


def csv_text(model: dict) -> str:
    """One row per record: scene, config, times, then ``METRIC@MASK`` (and ``count@MASK``) columns."""
    error_columns = [f"{name}@{mask}" for mask in MASKS for name in ("count", *METRICS)]
    record_columns = ["scene", "scene_hash", "family", "key", "label", "width", "height", "triangles",
                      *TIME_COLUMNS, "run_id"]
    buffer = io.StringIO()
    clock_columns = [f"{clock}_{stat}" for clock in CLOCKS for stat in TIME_STATS]
    columns = [*record_columns, *clock_columns, *CONFIG_COLUMNS, *error_columns]
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for scene in model["scenes"]:
        for record in scene["records"]:
            row = {k: record.get(k) for k in record_columns}
            row.update({f"{clock}_{stat}": record[clock][stat] for clock in CLOCKS for stat in TIME_STATS})
            row.update({k: record["config"][k] for k in CONFIG_COLUMNS})
            for column in error_columns:
                name, _, mask = column.partition("@")
                row[column] = record["errors"].get(mask, {}).get(name)
            writer.writerow({k: "" if v is None else v for k, v in row.items()})
    return buffer.getvalue()


def summary_text(model: dict) -> str:
    selection = model["selection"]
    lines = [f"harness sweep, preset {model['preset']}: {selection['metric']} on mask {selection['mask']}, "
             f"{selection['clock']} time", ""]
    for scene in model["scenes"]:
        count = len(scene["records"])
        lines.append(f"{scene['name']} ({count} configs; raster against the {scene['reference']})")
        lines += [f"  {s}" for s in scene["summary"]]
        lines += [f"  note: {n}" for n in scene["notes"]]
        lines.append("")
    for answer in model.get("budget", []):
        limits = ", ".join(f"{k} <= {v:g}" for k, v in answer["budget"].items())
        what = (f"{answer['label']} ({answer['seconds'] * 1e3:.3g} ms)" if answer["config"]
                else "no config is under the budget")
        lines.append(f"budget {limits} on {answer['mask']}, {answer['scene']} ({answer['family']}): {what}")
    return "\n".join(lines).rstrip() + "\n"


_COLOURS = {"flat": "tab:orange", "gouraud": "tab:green", "phong": "tab:blue", "llvm_ad_rgb": "tab:purple",
            "scalar_rgb": "tab:brown"}
_OFF_FRONT = " (not on the front)"


def _style(config: dict) -> tuple[str, str, str]:
    """Colour, marker and legend entry of a point: colour by shading (path: variant), marker by the knob
    that a raster config changes besides shading and tessellation (path: resolution)."""
    if config["backend"] == "path":
        scaled = config["scale"] != 1
        return (_COLOURS[config["variant"]], "v" if scaled else "o",
                config["variant"] + (f", resolution{_OFF_FRONT}" if scaled else ""))
    if config["ssaa"] != 1:
        marker, knob = "s", "SSAA"
    elif config["interp"] != "screen":
        marker, knob = "^", "perspective"
    elif config["dtype"] != "float32":
        marker, knob = "D", "float64"
    elif config["scale"] != 1:
        marker, knob = "v", f"resolution{_OFF_FRONT}"
    else:
        marker, knob = "o", "tessellation"
    return _COLOURS[config["shading"]], marker, f"{config['shading']}, {knob}"


def _short(record: dict, scene_tessellation: int | None) -> str:
    """Plot label: ``P32 ss2`` is Phong at tessellation 32 with SSAA 2x2 (``P*``: the scene's own, mixed)."""
    c = record["config"]
    if c["backend"] == "path":
        variant = "" if c["variant"] == "llvm_ad_rgb" else " scalar"
        return f"{c['spp']} spp{variant}" + (f" x{c['scale']:g}" if c["scale"] != 1 else "")
    tess = c["tessellation"] if c["tessellation"] is not None else scene_tessellation
    parts = [c["shading"][0].upper() + ("*" if tess is None else str(tess))]
    parts += [f"ss{c['ssaa']}"] * (c["ssaa"] != 1) + ["persp"] * (c["interp"] != "screen")
    parts += ["f64"] * (c["dtype"] != "float32") + [f"x{c['scale']:g}"] * (c["scale"] != 1)
    return " ".join(parts)


def plot_pareto(path: Path, scene: dict, *, metric: str, mask: str, clock: str) -> None:
    """Log-log ``metric`` on ``mask`` against median time, one panel per reference family, front marked.

    Points styled by :func:`_style`; the front is a step line with its points labelled by config (``P32
    ss2``: Phong, tessellation 32, SSAA 2x2).
    """
    families = [f for f in FAMILIES if any(r["family"] == f for r in scene["records"])]
    fig = figure((10.0, 5.0 * len(families)))
    axes = fig.subplots(len(families), 1, squeeze=False)[:, 0]
    for ax, family in zip(axes, families, strict=True):
        records = [r for r in scene["records"] if r["family"] == family]
        plotted = [r for r in records if (error_of(r, metric, mask) or 0) > 0]
        seen = set()
        for r in plotted:
            colour, marker, name = _style(r["config"])
            ax.scatter(r["seconds"] * 1e3, error_of(r, metric, mask), c=colour, marker=marker, s=22,
                       alpha=0.75, label=None if name in seen else name)
            seen.add(name)
        by_key = {r["key"]: r for r in plotted}
        front = [by_key[key] for key in scene["pareto"].get(family, []) if key in by_key]
        if front:
            t = np.array([r["seconds"] * 1e3 for r in front])
            e = np.array([error_of(r, metric, mask) for r in front])
            ax.step(t, e, where="post", color="black", linewidth=1, label="Pareto front")
            ax.scatter(t, e, facecolors="none", edgecolors="black", s=70, linewidths=1)
            for r, x, y in zip(front, t, e, strict=True):
                ax.annotate(_short(r, scene["tessellation"]), (x, y), textcoords="offset points",
                            xytext=(4, 4), fontsize=7)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_xlabel(f"median {'CPU' if clock == 'cpu' else 'wall'} time per frame (ms)")
        reference = scene["reference"] if family == "truth" else "converged path reference"
        ax.set_ylabel(f"{metric} on {mask} vs {reference}")
        hidden = len(records) - len(plotted)
        ax.set_title(f"{scene['name']}: {family}" + (f" ({hidden} with no or zero error not shown)" if hidden
                                                      else ""), fontsize=10)
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_legend_handles_labels()[0]:  # nothing plotted (every error zero): no legend, no warning
            ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    save_figure(fig, path)
