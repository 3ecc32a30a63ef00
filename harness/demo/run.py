"""The demo's orchestration: every stage in order, the report model, ``summary.json``."""

from __future__ import annotations

import hashlib
from datetime import UTC, datetime
from pathlib import Path

from harness.demo import artefacts, inverse, plans, references, renders, stability, sweep
from harness.demo._folder import relative
from harness.demo.stages import Progress, Stages
from harness.environment import environment
from harness.jsonio import write_json
from harness.refs import Item
from harness.report.labels import SUMMARY_COLUMNS, frame_time_note, metric_legend, summary_table


def run_demo(out_dir: str | Path = "out/demo", *, progress: Progress | None = None,
             size: tuple[int, int] | None = None, scale: float | None = None) -> dict:
    """Run the whole demo into ``out_dir``; returns a summary (also written to ``summary.json``, where the
    report's path is relative to ``out_dir``).

    ``progress(stage, done, total)`` is told how far each stage is (see :data:`Progress`). ``size`` (width,
    height) or ``scale`` (a factor on each scene's own width and height) renders the canonical scenes at
    another resolution (:mod:`harness.demo`).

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
    ref_dir, manifest = references.build_references(out, scenes, stages, size=size, scale=scale)
    done = stages.stage("compiling the rasterizer", 1)
    compile_raster()
    done()
    report_scenes, summary_rows = renders.render_and_compare(out, ref_dir, scenes, stages, sizes)
    sections = artefacts.run_artefact_analyses(out, scene_paths[0].parent, stages, sizes)
    sections.append(sweep.sweep_section(out, sweep.run_short_sweep(out, scene_paths[0].parent, stages)))
    sections.append(plans.plans_section(plans.run_plans(scenes, stages)))
    sections.append(stability.run_stability_section(stages))
    sections.append(inverse.run_inverse_section(out, stages))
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
                  "aliasing (silhouette and self-occlusion bands) never hides or inflates shading error "
                  "(interior)."),
        "summary": summary_table(summary_rows, renders.FRAME_REPEATS),
        "metrics": metric_legend(),
        "scenes": report_scenes,
        "sections": sections + [_timing_section(stages.times)],
        "reference_set": {"path": relative(ref_dir, out), "manifest": relative(manifest_copy, out),
                          "manifest_sha256": _sha256(manifest_copy), "items": len(manifest["items"]),
                          "description": _resolution_line(rendered, size, scale)},
        "environment": environment(variant),
    }
    index = write_report(out, model)
    resolution = {"size": list(size) if size else None, "scale": scale,
                  "scenes": {key: list(sides) for key, sides in rendered.items()}}
    summary = {"report": relative(index, out), "columns": list(SUMMARY_COLUMNS), "rows": summary_rows,
               "frame_time": frame_time_note(renders.FRAME_REPEATS), "stage_seconds": stages.times,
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


def _sha256(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()
