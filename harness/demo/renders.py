"""The demo's raster stage: every shading of every scene, compared with its reference, and timed per frame."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from harness.bench.timing import time_renders
from harness.demo._folder import relative
from harness.demo.stages import Stages
from harness.imageio import write_exr_image, write_png_preview
from harness.jsonio import write_json
from harness.refs import Item
from harness.report.labels import HEATMAP_CAPTION, SUMMARY_ERRORS, materials_line, shown_metrics
from harness.report.viewer import write_viewer_data
from harness.vocabulary import SHADINGS

#: Colour-only frames timed for the summary's frame time, after one warm-up frame (:func:`frame_ms`).
FRAME_REPEATS = 5


def render_and_compare(out: Path, ref_dir: Path, scenes: list[str], stages: Stages,
                       sizes: dict[str, tuple[int, int] | None] | None = None) -> tuple[list, list]:
    """Raster renders and comparisons of ``scenes``, each at ``sizes[scene]`` (None or absent: its own);
    (the report's scenes, the summary rows in :data:`harness.report.labels.SUMMARY_COLUMNS`' order)."""
    from harness.imageio import read_image
    from harness.metrics import compare, error_map, standard_masks, write_error_maps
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
        renders, all_metrics, layers, flip_maps = [], {}, {"reference": reference}, {}
        for shading in SHADINGS:
            result = render(scene, shading=shading)
            test = result.rgb.astype(np.float64)
            exr = render_dir / f"{shading}.exr"
            write_exr_image(exr, result.rgb, result.aovs, metadata={"backend": "raster", "shading": shading,
                                                                    "scene_hash": scene.content_hash()})
            write_png_preview(exr.with_suffix(".png"), result.rgb)
            metrics = compare(reference, test, masks=masks)
            layers[shading] = test
            flip_maps[shading] = {"flip": error_map(reference, test, "flip")}
            all_metrics[shading] = metrics
            maps = write_error_maps(compare_dir, shading, reference, test, kinds=("abs",))
            renders.append({
                "label": shading, "png": relative(exr.with_suffix(".png"), out), "exr": relative(exr, out),
                "heatmap_png": relative(Path(maps["abs"]["png"]), out), "metrics": shown_metrics(metrics),
            })
            summary_rows.append([stem, shading, *_summary_errors(metrics), frame_ms(scene, shading)])
            advance()
        write_json(compare_dir / "metrics.json", all_metrics)
        resolution = f"Rendered at {scene.camera.width}×{scene.camera.height} pixels" + (
            " (instead of the scene file's own resolution)" if item.size else "")
        report_scenes.append({
            "name": stem,
            "description": f"{_description(scene_file)} {materials_line(scene)} {resolution}.".strip(),
            "reference": {"png": relative(ref_dir / f"{stem}.png", out),
                          "exr": relative(ref_dir / f"{stem}.exr", out)},
            "renders": renders,
            "heatmap_caption": HEATMAP_CAPTION,
            "viewer": write_viewer_data(out, stem, layers, aovs=ref_aovs, masks=masks, error_maps=flip_maps),
        })
    return report_scenes, summary_rows


#: Where the reference lacks a summary mask: the interior is all of a scene without silhouettes; any other
#: missing mask (no highlight pixels) leaves its cell empty.
_SUMMARY_FALLBACK = {"interior": "all"}


def _summary_errors(metrics: dict) -> list:
    """The summary row's errors, one per (metric, mask) of :data:`harness.report.labels.SUMMARY_ERRORS`."""
    return [metrics.get(mask, metrics.get(_SUMMARY_FALLBACK.get(mask), {})).get(metric)
            for metric, mask in SUMMARY_ERRORS]


def frame_ms(scene, shading: str) -> float:
    """The rasterizer's frame time of ``scene`` in ``shading``, in ms: the median of :data:`FRAME_REPEATS`
    colour-only renders (``aovs=()``) after a warm-up render, as the benchmarks time a render, so that the
    first call's compilation and cache loading are not counted."""
    from harness.raster import render

    return time_renders(lambda: render(scene, shading=shading, aovs=()), FRAME_REPEATS)["median_s"] * 1e3


def _description(scene_file: str) -> str:
    import tomllib

    with open(scene_file, "rb") as f:
        return tomllib.load(f).get("description", "")
