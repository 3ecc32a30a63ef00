"""What the demo's report shows of the model and what it calls it, read from :mod:`harness.registry`: the metric
legend, the masks and metrics of each scene's table, a scene's materials line and the summary table's columns."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from harness.registry import METRIC_INFO, REPORT_MASKS, specular_model

#: The metrics each scene's table shows: every registered metric, in the registry's order (metrics.json holds
#: all that :func:`harness.metrics.compare` computes).
REPORT_METRICS = tuple(METRIC_INFO)
#: The scale of the demo's error heat maps.
HEATMAP_CAPTION = "|raster − reference| per pixel (max over RGB), linear radiance"
#: The errors of the summary table, one column each: (metric, mask).
SUMMARY_ERRORS = (("rmse", "all"), ("rmse", "interior"), ("flip", "all"), ("max_abs", "highlight"))
#: The summary table's last column: the rasterizer's frame time.
FRAME_COLUMN = "raster ms/frame"
#: The summary table's columns: scene, shading, :data:`SUMMARY_ERRORS` by label, :data:`FRAME_COLUMN`.
SUMMARY_COLUMNS = ("scene", "shading", *(f"{METRIC_INFO[metric].label} {mask}" for metric, mask in SUMMARY_ERRORS),
                   FRAME_COLUMN)


def metric_legend() -> dict[str, dict[str, str]]:
    """The report model's ``metrics``: label, better direction and description of each of :data:`REPORT_METRICS`."""
    return {name: {"label": METRIC_INFO[name].label,
                   "better": "higher" if METRIC_INFO[name].higher_is_better else "lower",
                   "description": METRIC_INFO[name].description} for name in REPORT_METRICS}


def shown_metrics(metrics: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """A render's comparison (mask -> metrics, as :func:`harness.metrics.compare` reports it) cut to what its
    scene's table shows: the masks of :data:`~harness.registry.REPORT_MASKS`, each with its pixel count and
    :data:`REPORT_METRICS`."""
    return {mask: {"count": row["count"], **{name: row[name] for name in REPORT_METRICS}}
            for mask, row in metrics.items() if mask in REPORT_MASKS}


def materials_line(scene) -> str:
    """The scene's materials with their specular model and exponent, e.g. ``Materials: plastic (Phong (R·V)ⁿ,
    n = 60).``; empty without materials."""
    parts = [f"{name} ({specular_model(mat.model).label}, n = {mat.n:g})" for name, mat in scene.materials.items()]
    return f"Materials: {', '.join(parts)}." if parts else ""


def frame_time_note(frame_repeats: int) -> str:
    """What :data:`FRAME_COLUMN` is: a median of ``frame_repeats`` colour-only frames after a warm-up one."""
    return f"median of {frame_repeats} colour-only frames (no AOVs) after a warm-up frame, wall time"


def summary_table(rows: list[list], frame_repeats: int) -> dict[str, Any]:
    """The report's summary table of ``rows`` (one per scene and shading, in :data:`SUMMARY_COLUMNS`' order),
    with a caption that says what the frame time is."""
    return {"columns": list(SUMMARY_COLUMNS), "rows": rows,
            "caption": f"{FRAME_COLUMN}: {frame_time_note(frame_repeats)}; the first call's compilation and cache "
                       "loading are not in it."}
