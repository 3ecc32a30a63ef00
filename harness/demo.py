"""``harness demo``: the main job. References, all shadings, comparisons, artefacts, a short sweep, a report.

Everything goes under one folder (default ``out/demo``)::

    reference/                 the canonical reference set (analytic + mesh geometry), resumable
    renders/<scene>/<shading>.exr|png   rasterizer output
    compare/<scene>/…          error heat maps (EXR + PNG) and metrics.json
    artefacts/<scene>/…        Mach-band, highlight and flat-shading analyses (JSON + figures)
    sweep/…                    the quick speed/accuracy sweep (results.jsonl, sweep.csv/json, Pareto plots)
    inverse/…                  the photometric-stereo and material-fit accuracy study
    index.html                 the report (opens from disk)

A rerun reuses the reference set and the sweep's measurements (only missing or stale items are redone) and
recomputes the rest.

``size`` (width, height) or ``scale`` (a factor on each scene's own width and height) renders the canonical
scenes at another resolution: the reference set (rendered for that resolution: a set of another resolution in
the folder is rendered again, as for an edited scene), the rasterizer's renders, the comparisons and the
artefact analyses. The sweep, the render plans, the stability cases and the inverse study measure at their own
resolutions. ``summary.json`` and the report say the resolution of every scene.
"""

from __future__ import annotations

import copy
import hashlib
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from harness.environment import environment
from harness.imageio import write_exr_image, write_png_preview
from harness.jsonio import write_json
from harness.refs import Item
from harness.vocabulary import SHADINGS

#: The metrics the report shows per scene (all of them are in metrics.json).
REPORT_METRICS = ("rmse", "max_abs", "psnr", "ssim", "flip", "delta_e")
REPORT_MASKS = ("all", "interior", "silhouette_band", "highlight", "shadowed")
#: Artefact analyses the demo runs (scene, what it shows); the highlight sweep is trimmed to keep the demo
#: to minutes: fewer tessellations and sphere orientations than `harness artefacts` uses.
ARTEFACT_SCENES = ("mach_cylinder", "specular_sphere")
DEMO_TESSELLATIONS = (4, 6, 8, 12, 16, 24, 32, 48)
DEMO_EXPONENTS = (10.0, 60.0, 300.0)
DEMO_ORIENTATIONS = 4

METRIC_INFO = {
    "rmse": {"label": "RMSE", "better": "lower", "description": "Root mean square difference of linear RGB."},
    "max_abs": {"label": "max |Δ|", "better": "lower", "description": "Largest absolute difference of any channel."},
    "psnr": {"label": "PSNR dB", "better": "higher",
             "description": "Peak signal-to-noise ratio against the reference's maximum."},
    "ssim": {"label": "SSIM", "better": "higher", "description": "Structural similarity (scikit-image)."},
    "flip": {"label": "FLIP", "better": "lower",
             "description": "NVIDIA FLIP on the sRGB previews at 67 pixels per degree (0 = identical)."},
    "delta_e": {"label": "ΔE00", "better": "lower", "description": "Mean CIEDE2000 colour difference."},
}


#: ``progress(stage, done, total)``: told when a stage starts (done = 0), at each step, and when a stage
#: learns its true size.
Progress = Callable[[str, int, int], None]


class Stages:
    """The demo's stages: how long each took (``times``), and what to tell ``progress`` as they go."""

    def __init__(self, progress: Progress | None = None):
        self.report = progress or (lambda stage, done, total: None)
        self.times: dict[str, float] = {}

    def stage(self, name: str, total: int) -> Stage:
        """Start stage ``name`` of ``total`` steps; call the result as each step is done."""
        return Stage(self, name, total)


class Stage:
    """One stage of :class:`Stages`: ``stage()`` marks a step done, ``resize()`` corrects the step count."""

    def __init__(self, stages: Stages, name: str, total: int):
        self.stages, self.name, self.total, self.done = stages, name, total, 0
        self.start = time.perf_counter()
        stages.report(name, 0, total)

    def __call__(self) -> None:
        self.done += 1
        self.total = max(self.total, self.done)
        self.stages.report(self.name, self.done, self.total)
        self.stages.times[self.name] = time.perf_counter() - self.start

    def resize(self, total: int) -> None:
        self.total = total
        self.stages.report(self.name, self.done, total)


def _relative(path: Path, root: Path) -> str:
    return path.relative_to(root).as_posix()


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def build_references(out: Path, scenes: list[str], stages: Stages, *, size: tuple[int, int] | None = None,
                     scale: float | None = None) -> tuple[Path, dict]:
    from harness import refs

    items = refs.reference_items(scenes, geometries=("analytic", "mesh"), size=size, scale=scale)
    advance = stages.stage("reference set (Mitsuba)", len(items))
    ref_dir = out / "reference"
    manifest = refs.build(items, ref_dir, progress=lambda *a: advance())
    _, problems = refs.verify(ref_dir)
    if problems:
        raise RuntimeError(f"reference set {ref_dir} does not verify: {problems[0]}")
    return ref_dir, manifest


def render_and_compare(out: Path, ref_dir: Path, scenes: list[str], stages: Stages,
                       sizes: dict[str, tuple[int, int] | None] | None = None) -> tuple[list, list]:
    """Raster renders and comparisons of ``scenes``, each at ``sizes[scene]`` (None or absent: its own)."""
    from harness.imageio import read_image
    from harness.metrics import compare, standard_masks, write_error_maps
    from harness.raster import render

    advance = stages.stage("raster renders + comparisons", len(scenes) * len(SHADINGS))
    report_scenes, summary_rows = [], []
    for scene_file in scenes:
        item = Item(scene_file, size=(sizes or {}).get(scene_file))
        scene = item.load()  # as the reference set rendered it
        stem = item.key  # the reference set's file name, which also names this scene's folders
        reference, ref_aovs = read_image(ref_dir / f"{stem}.exr")
        masks = standard_masks(ref_aovs)
        render_dir, compare_dir = out / "renders" / stem, out / "compare" / stem
        render_dir.mkdir(parents=True, exist_ok=True)
        renders, all_metrics = [], {}
        for shading in SHADINGS:
            result = render(scene, shading=shading)
            test = result.rgb.astype(np.float64)
            exr = render_dir / f"{shading}.exr"
            write_exr_image(exr, result.rgb, result.aovs, metadata={"backend": "raster", "shading": shading,
                                                                    "scene_hash": scene.content_hash()})
            write_png_preview(exr.with_suffix(".png"), result.rgb)
            metrics = compare(reference, test, masks=masks)
            all_metrics[shading] = metrics
            maps = write_error_maps(compare_dir, shading, reference, test, kinds=("abs",))
            renders.append({
                "label": shading, "png": _relative(exr.with_suffix(".png"), out), "exr": _relative(exr, out),
                "heatmap_png": _relative(Path(maps["abs"]["png"]), out),
                "metrics": {m: {"count": row["count"], **{k: row[k] for k in REPORT_METRICS}}
                            for m, row in metrics.items() if m in REPORT_MASKS},
            })
            whole, interior = metrics["all"], metrics.get("interior", metrics["all"])
            summary_rows.append([stem, shading, whole["rmse"], interior["rmse"], whole["flip"],
                                 metrics.get("highlight", {}).get("max_abs"), sum(result.timings.values()) * 1e3])
            advance()
        write_json(compare_dir / "metrics.json", all_metrics)
        resolution = f"Rendered at {scene.camera.width}×{scene.camera.height} pixels" + (
            " (instead of the scene file's own resolution)" if item.size else "")
        report_scenes.append({
            "name": stem,
            "description": f"{_description(scene_file)} {_materials_line(scene)} {resolution}.".strip(),
            "reference": {"png": _relative(ref_dir / f"{stem}.png", out),
                          "exr": _relative(ref_dir / f"{stem}.exr", out)},
            "renders": renders,
            "heatmap_caption": "|raster − reference| per pixel (max over RGB), linear radiance",
        })
    return report_scenes, summary_rows


#: The specular term of each model, as the report names it.
SPECULAR_TERMS = {"phong": "Phong (R·V)ⁿ", "blinn-phong": "Blinn-Phong (N·H)ⁿ"}


def _materials_line(scene) -> str:
    """The scene's materials with their specular model and exponent, e.g. ``Materials: plastic (Phong (R·V)ⁿ,
    n = 60).``"""
    parts = [f"{name} ({SPECULAR_TERMS[mat.model]}, n = {mat.n:g})" for name, mat in scene.materials.items()]
    return f"Materials: {', '.join(parts)}." if parts else ""


def _description(scene_file: str) -> str:
    import tomllib

    with open(scene_file, "rb") as f:
        return tomllib.load(f).get("description", "")


def run_artefact_analyses(out: Path, scenes_dir: Path, stages: Stages,
                          sizes: dict[str, tuple[int, int] | None] | None = None) -> list[dict]:
    """The artefact analyses of :data:`ARTEFACT_SCENES`, each at ``sizes[str(scene file)]`` (None or absent:
    its own resolution)."""
    from harness.analysis.run import run_artefacts

    advance = stages.stage("artefact analyses", len(ARTEFACT_SCENES))
    results = {}
    for name in ARTEFACT_SCENES:
        scene_file = scenes_dir / f"{name}.toml"
        results[name] = run_artefacts(scene_file, out / "artefacts" / name,
                                      tessellations=DEMO_TESSELLATIONS, exponents=DEMO_EXPONENTS,
                                      orientations=DEMO_ORIENTATIONS, study=name == "mach_cylinder",
                                      size=(sizes or {}).get(str(scene_file)))
        advance()
    return _artefact_sections(out, results)


def _artefact_sections(out: Path, results: dict) -> list[dict]:
    sections = []
    mach = results["mach_cylinder"]
    folder = out / "artefacts" / "mach_cylinder"
    rows = []
    for shading, m in mach["mach"]["shadings"].items():
        rows.append([shading, m["gradient_jump"]["mean"], m["gradient_jump"]["max"], m["band"]["mean"],
                     m["band"]["max"]])
    viewing = mach["mach"]["viewing"]
    sections.append({
        "id": "mach-bands", "title": "Mach bands",
        "text": ("Gouraud shading makes the intensity continuous across polygon edges but not its derivative; "
                 "the eye's lateral inhibition exaggerates the kink into bright and dark bands. The gradient "
                 "jump is the change of slope across rasterized edges (luminance per pixel) in excess of the "
                 "reference's at the same pixels; the band strength is a centre-surround (difference of "
                 f"Gaussians) response on CIE L*, at {viewing['pixels_per_degree']:g} pixels per degree "
                 f"(centre {viewing['centre_arcmin']:g}′, surround {viewing['surround_arcmin']:g}′), "
                 "test minus reference, near edges."),
        "figures": [{"png": _relative(folder / f, out), "caption": f} for f in mach["mach"]["figures"]],
        "tables": [{"title": "mach_cylinder: edge artefacts", "columns": ["shading", "gradient jump mean",
                                                                         "gradient jump max", "band ΔL* mean",
                                                                         "band ΔL* max"], "rows": rows}],
    })
    spec = results["specular_sphere"]
    folder = out / "artefacts" / "specular_sphere"
    hl = spec["highlights"]
    sections.append({
        "id": "highlights", "title": "Highlights",
        "text": ("The seed: Gouraud shading misses or smears highlights when the polygon count is low, since "
                 "the highlight exists only where a vertex catches it. Loss = 1 − peak(test)/peak(reference), "
                 "averaged over sphere orientations; the shift is the highlight centroid's distance in pixels."),
        "figures": [{"png": _relative(folder / f, out), "caption": f} for f in hl["figures"]],
        "tables": _highlight_tables(hl),
    })
    flat = mach.get("flat")
    if flat:
        folder = out / "artefacts" / "mach_cylinder"
        sections.append({
            "id": "flat-shading", "title": "Flat shading and its assumptions",
            "text": ("Flat shading is exact only when the polygon is the true surface and light and viewer are "
                     "far away (N·L, V·R constant over the polygon). The study renders a faceted sphere as each "
                     "assumption is broken in turn."),
            "figures": [{"png": _relative(folder / f, out), "caption": f} for f in flat["figures"]],
        })
    return sections


def _highlight_tables(hl: dict) -> list[dict]:
    sweep = hl.get("sweep")
    if not sweep:
        return []
    rows = []
    for shading, by_n in sweep["results"].items():
        for n, entries in by_n.items():
            for e in entries:
                m = e.get("averaged") or e["single"]
                rows.append([shading, float(n), e["tessellation"], m["loss"], m["centroid_shift_px"],
                             m["area_ratio"]])
    return [{"title": f"Highlight against tessellation and exponent (mean over {sweep['orientations']} "
                      "orientations)", "columns": ["shading", "n", "tessellation", "loss", "centroid shift px",
                                                   "area ratio"], "rows": rows}]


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


def _sweep_section(out: Path, sweep: dict) -> dict:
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
        "figures": [{"png": _relative(Path(scene["plot"]), out), "caption": f"{scene['name']}: error against time"}
                    for scene in model["scenes"]],
        "tables": [{"title": "Cheapest configuration under an error budget (mask all)",
                    "columns": ["budget", "scene", "reference", "config", "ms", "x baseline", "error"],
                    "rows": rows}],
    }


def run_plans(scenes: list[str], stages: Stages) -> dict:
    from harness.bench.plans import bench_plans

    advance = stages.stage("render plans (minimal vs full)", 1)
    # 320×240 so that the render, not the call overhead, is what the two plans differ in.
    result = bench_plans(scenes, repeats=5, backends=("mitsuba", "raster"), resolution=(320, 240))
    advance()
    return result


def _plans_section(bench: dict) -> dict:
    rows = []
    for name, backends in bench["scenes"].items():
        for backend, b in backends.items():
            plan = b["plan"]
            terms = ",".join(t for t in ("ambient", "diffuse", "specular") if plan.get(t))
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


def run_stability_section(stages: Stages) -> dict:
    from harness.stability.cases import run_cases
    from harness.stability.cosn import cos_power_table, issue_example

    advance = stages.stage("numerical stability", 1)
    cos_rows, example, rows = cos_power_table(), issue_example(), run_cases()
    advance()

    def num(x):
        return None if x is None else float(x)

    failed = sum(not r.passed for r in rows)
    return {
        "id": "stability", "title": "Numerical stability at the extremes",
        "text": (f"cos({example['alpha']:g})^{example['n']:g} is {example['exact']:.6f}; the naive float32 "
                 f"pow(R·V, n) gives {example['naive_float32']:.6f}, the stable "
                 f"exp(n·log1p(−|R−V|²/2)) used by every backend {example['stable_float32']:.6f}. The sweep "
                 f"of extremes ({len(rows)} rows, {failed} failed) checks that both backends in both precisions "
                 "stay finite, bounded and within tolerance of the float64 oracle."),
        "tables": [
            {"title": "cosⁿα in float32: max relative error over 512 orientations",
             "columns": ["n", "α", "naive pow", "stable", "verdict"],
             "rows": [[r.n, r.alpha, num(r.naive_error), num(r.stable_error), "pass" if r.passed else "FAIL"]
                      for r in cos_rows]},
            {"title": "extremes: error against the float64 oracle (fraction of the case's scale)",
             "columns": ["case", "backend", "precision", "max error", "tolerance", "verdict"],
             "rows": [[r.case, r.backend, r.precision, num(r.verdict and r.verdict.max_error),
                       num(r.verdict and r.verdict.tolerance), r.note or ("pass" if r.passed else "FAIL")]
                      for r in rows]},
        ],
    }


def run_inverse_section(out: Path, stages: Stages) -> dict:
    from harness.inverse.study import accuracy_study

    advance = stages.stage("inverse Phong (accuracy study)", 1)
    folder = out / "inverse"
    study = accuracy_study(folder, quick=True)
    advance()
    columns = ["factor", "value", "solver", "mean_deg", "median_deg", "p95_deg", "valid_fraction"]

    def cell(v):
        return None if isinstance(v, float) and v != v else v  # NaN (no pixels) shown as "–"

    fit_columns = ["fit", "iterations", "kd_error", "ks_error", "n_error"]
    return {
        "id": "inverse", "title": "Inverse Phong: normals and material from images",
        "text": ("Photometric stereo under the seed's model recovers a per-pixel normal and albedo from K images "
                 "under known lights (least squares on the Lambert term, specular and shadowed samples "
                 "rejected, ill-conditioned pixels flagged); the material fit recovers kd, ks and n through "
                 "Mitsuba's automatic differentiation of our plugins. Normal errors in degrees against the "
                 "reference's normal AOV."),
        "figures": [{"png": _relative(folder / f, out), "caption": f} for f in study["files"] if f.endswith(".png")],
        "tables": [
            {"title": "normal recovery", "columns": columns,
             "rows": [[cell(r[c]) for c in columns] for r in study["rows"]]},
            {"title": "material fit (relative errors)", "columns": fit_columns,
             "rows": [[cell(r.get(c)) for c in fit_columns] for r in study["fits"]]},
        ],
    }


def run_demo(out_dir: str | Path = "out/demo", *, progress: Progress | None = None,
             size: tuple[int, int] | None = None, scale: float | None = None) -> dict:
    """Run the whole demo into ``out_dir``; returns a summary (also written to ``summary.json``, where the
    report's path is relative to ``out_dir``).

    ``progress(stage, done, total)`` is told how far each stage is (see :data:`Progress`). ``size`` (width,
    height) or ``scale`` (a factor on each scene's own width and height) renders the canonical scenes at
    another resolution (module docstring).

    Raises
    ------
    harness.errors.ParameterError
        Naming ``size`` or ``scale`` for a bad value or both given, before anything is written.
    """
    from harness.raster import compile as compile_raster
    from harness.report import write_report
    from harness.scene.catalog import canonical_scene_paths

    out = Path(out_dir)
    scene_paths = canonical_scene_paths()
    scenes = [str(p) for p in scene_paths]
    sizes = scene_sizes(size, scale, scenes)  # checks size and scale before anything is written
    out.mkdir(parents=True, exist_ok=True)
    stages = Stages(progress)
    ref_dir, manifest = build_references(out, scenes, stages, size=size, scale=scale)
    done = stages.stage("compiling the rasterizer", 1)
    compile_raster()
    done()
    report_scenes, summary_rows = render_and_compare(out, ref_dir, scenes, stages, sizes)
    sections = run_artefact_analyses(out, scene_paths[0].parent, stages, sizes)
    sections.append(_sweep_section(out, run_short_sweep(out, scene_paths[0].parent, stages)))
    sections.append(_plans_section(run_plans(scenes, stages)))
    sections.append(run_stability_section(stages))
    sections.append(run_inverse_section(out, stages))
    variant = next(iter(manifest["items"].values()))["variant"]
    # (width, height) of each scene's references, as their records say.
    rendered = {Item(s).key: (manifest["items"][Item(s).key]["width"], manifest["items"][Item(s).key]["height"])
                for s in scenes}
    manifest_copy = out / "reference" / "manifest.json"
    model = {
        "title": "shading-harness: rasterized shading against the truth",
        "subtitle": "flat, Gouraud and Phong shading of the seed's Phong model, against Mitsuba 3 references",
        "generated": datetime.now(UTC).isoformat(timespec="seconds"),
        "intro": ("Every scene is rendered from one description twice: by Mitsuba 3 with our plugins "
                  "(exact analytic shapes, one sample at each pixel centre: the reference) and by our "
                  "rasterizer in flat, Gouraud and Phong shading (screen-space interpolation, as the seed's "
                  "scan-line formulas). Errors are reported for the whole image and per mask, so that edge "
                  "aliasing (silhouette band) never hides or inflates shading error (interior)."),
        "summary": {"columns": ["scene", "shading", "RMSE all", "RMSE interior", "FLIP all",
                                "max |Δ| highlight", "raster ms"], "rows": summary_rows},
        "metrics": {k: METRIC_INFO[k] for k in REPORT_METRICS},
        "scenes": report_scenes,
        "sections": sections + [_timing_section(stages.times)],
        "reference_set": {"path": _relative(ref_dir, out), "manifest": _relative(manifest_copy, out),
                          "manifest_sha256": _sha256(manifest_copy), "items": len(manifest["items"]),
                          "description": _resolution_line(rendered, size, scale)},
        "environment": environment(variant),
    }
    index = write_report(out, model)
    resolution = {"size": list(size) if size else None, "scale": scale,
                  "scenes": {key: list(sides) for key, sides in rendered.items()}}
    summary = {"report": _relative(index, out), "rows": summary_rows, "stage_seconds": stages.times,
               "resolution": resolution}
    write_json(out / "summary.json", summary)
    return {**summary, "report": str(index)}


def scene_sizes(size: tuple[int, int] | None = None, scale: float | None = None,
                scenes: list[str] | None = None) -> dict[str, tuple[int, int] | None]:
    """Scene file (default: the canonical scenes) -> the (width, height) the demo renders it at instead of its
    own; None for each without ``size`` or ``scale``.

    Raises
    ------
    harness.errors.ParameterError
        Naming ``size`` or ``scale`` for a bad value or both given.
    """
    from harness.refs import reference_items
    from harness.scene.catalog import canonical_scene_paths

    scenes = [str(p) for p in canonical_scene_paths()] if scenes is None else scenes
    return {item.scene: item.size for item in reference_items(scenes, size=size, scale=scale)}


def _resolution_line(rendered: dict[str, tuple[int, int]], size: tuple[int, int] | None,
                     scale: float | None) -> str:
    """The report's sentence on the resolution of the references (scene -> (width, height))."""
    sides = sorted(set(rendered.values()))
    shown = ", ".join(f"{w}×{h}" for w, h in sides)
    if size:
        return f"Every scene rendered at {shown} pixels instead of its own resolution."
    if scale is not None:
        return f"Every scene rendered at {scale:g} times its own resolution: {shown} pixels."
    return f"Every scene at its own resolution: {shown} pixels."


def _timing_section(times: dict[str, float]) -> dict:
    return {"id": "run", "title": "This run", "text": "Wall-clock time of each stage of the demo.",
            "tables": [{"title": "stages", "columns": ["stage", "seconds"],
                        "rows": [[k, round(v, 2)] for k, v in times.items()]}]}
