"""The static HTML report: one self-contained ``index.html`` beside the images it shows.

:func:`write_report` turns a *report model* (a dict, JSON-serialisable, filled in by ``harness demo``) into
``out_dir/index.html``. The page opens from disk (``file://``): no server, no external URL (a
Content-Security-Policy forbids loading anything from outside the folder), only inline CSS. Every string is
HTML-escaped. No script runs, unless a scene has a ``viewer`` (:mod:`harness.report.viewer`): then the
viewers' own inline script (allowed by its hash) and their data files beside the page.

The report is built up as features land: every key but ``title`` is optional, and a section whose data is
absent is left out (with its entry in the table of contents), never shown empty or broken.

Model schema
------------
All paths are relative to ``out_dir``, with ``/`` as separator, and must stay inside it (no ``..``, no URL).
Images (``png`` keys) are PNG or JPEG files; :func:`write_report` checks that each file exists and decodes.
"Text" is plain text; a blank line separates paragraphs. Table cells and environment values are scalars:
``str``, ``int``, ``float`` (``inf``/``nan`` allowed), ``bool`` or ``None`` (shown as "–"). Unknown keys are
rejected, so a misspelt key fails loudly instead of silently dropping its section.

``title`` : str, required
    The page title.
``subtitle`` : str
    One line under the title.
``generated`` : str
    ISO 8601 time of the run, e.g. ``datetime.now(timezone.utc).isoformat(timespec="seconds")``.
``intro`` : text
    Paragraphs under the header, before the table of contents.
``summary`` : table
    The demo's summary table, the first section. A *table* is ``{"columns": [str, ...], "rows": [[cell, ...],
    ...], "title": str (optional), "caption": str (optional), "links": [anchor or None, ...] (optional)}``;
    every row has one cell per column, and ``links`` one entry per row: the id of a section of the page
    (``scene-<slug>``, say) that the row's first cell links to. Columns whose cells are all numbers (or None)
    are right-aligned.
``metrics`` : {metric name: {"label": str, "better": "lower" | "higher", "description": str}}
    How to show the metrics of the scenes' tables (all three keys optional): the column header, the
    direction (an arrow in the header; the best value of each mask is set in bold) and a sentence for the
    "Metrics" glossary section (present when any metric has a description).
``scenes`` : list of scene
    One subsection each, under "Scenes" (or ``scenes_title``: "Cases", say), with the id
    ``scene-<slug of name>``. A scene is:

    - ``name`` (str, required, unique), ``description`` (text);
    - ``reference``: ``{"png": preview, "exr": linear image (optional)}`` (a scene without one shows no image
      tiles: its ``viewer``, say, shows the images);
    - ``renders`` (list, may be empty; only beside a ``reference``): ``{"label": str (unique in the scene, e.g. "flat",
      "gouraud", "phong"), "png": preview, "exr": linear image, "heatmap_png": error heat map,
      "metrics": {mask name: {"count": int, metric: value, ...}}}``, all but ``label`` and ``png``
      optional. ``metrics`` is what :func:`harness.metrics.compare.compare` returns: a value is a scalar or
      a dict of scalars (such as ``z_test``'s), which is spread over ``metric.key`` columns;
    - ``heatmap_caption`` (str): the scale of the heat maps, shown beside them;
    - ``viewer``: the spec :func:`harness.report.viewer.write_viewer_data` returned for the scene's layers
      (reference first), AOVs and masks: an interactive viewer under the images, its data loaded when shown;
    - ``text``, ``figures``, ``tables``: more content, as for a section.

    The reference and the renders are shown side by side (each preview links to its EXR), the heat maps
    under them, then one metric table: a group of rows per mask (name, pixel count), a row per render, a
    column per metric. Images at most :data:`~harness.report._render.PIXEL_ART_MAX_WIDTH` pixels wide are
    enlarged, pixelated.
``scenes_title`` : str
    The heading of the scenes' section (default "Scenes").
``sections`` : list of section
    Analysis sections (Mach bands, highlights, speed against accuracy, stability, render plans, ...), in
    order, after the scenes: ``{"id": anchor ([a-z][a-z0-9_-]*, unique, not one of
    :data:`~harness.report._model.RESERVED_IDS` nor ``scene-*``), "title": str, "text": text,
    "figures": [{"png": image, "caption": str, "alt": str}], "tables": [table]}``.
``reference_set`` : {"path": str, "manifest": file, "manifest_sha256": 64 hex digits, "items": int,
"description": text}
    Which references were compared against: ``path`` is shown as text (where the set lives), ``manifest`` is
    a copy inside the report, linked.
``environment`` : {str: scalar}
    Versions, Mitsuba variant, CPU, LLVM path, ...: a two-column table, the last section.

Example
-------
::

    {
        "title": "Shading against the truth",
        "generated": "2025-01-31T12:00:00+00:00",
        "environment": {"mitsuba": "3.9.0", "variant": "llvm_ad_rgb", "cpu": "2 cores"},
        "reference_set": {"path": "reference/", "manifest": "reference/manifest.json",
                          "manifest_sha256": "9f86d0...", "items": 12},
        "summary": {"columns": ["scene", "shading", "mean_abs"], "rows": [["sphere", "phong", 0.0123]]},
        "metrics": {"mean_abs": {"label": "mean |Δ|", "better": "lower",
                                 "description": "Mean absolute difference of linear radiance."}},
        "scenes": [{
            "name": "sphere", "description": "One sphere, one point light.",
            "reference": {"png": "sphere/reference.png", "exr": "sphere/reference.exr"},
            "renders": [{"label": "phong", "png": "sphere/phong.png", "exr": "sphere/phong.exr",
                         "heatmap_png": "sphere/phong_error.png",
                         "metrics": {"all": {"count": 19200, "mean_abs": 0.0123, "ssim": None}}}],
        }],
        "sections": [{"id": "mach-bands", "title": "Mach bands", "text": "Gouraud shading ...",
                      "figures": [{"png": "mach/profile.png", "caption": "Luminance along a scan line."}],
                      "tables": [{"title": "Band contrast", "columns": ["shading", "contrast"],
                                  "rows": [["gouraud", 0.08]]}]}],
    }
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

from harness.atomic import atomic_path
from harness.report._model import scene_id, validate_model
from harness.report._render import format_value, render_html

__all__ = ["format_value", "scene_id", "validate_model", "write_report"]


def write_report(out_dir: str | Path, model: Mapping[str, Any]) -> Path:
    """Validate ``model`` against the files in ``out_dir`` and write ``out_dir/index.html`` atomically.

    Parameters
    ----------
    out_dir
        The report folder: an existing directory holding every file the model names.
    model
        The report model (schema in :mod:`harness.report`).

    Returns
    -------
    Path
        ``out_dir / "index.html"``.

    Raises
    ------
    ValueError
        If ``out_dir`` is not a directory or :func:`validate_model` rejects the model (the message names the
        key). An existing ``index.html`` is then left as it was.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ValueError(f"out_dir: {out_dir} is not a directory; create it and write the images first")
    validate_model(model, out_dir)
    page = render_html(model, out_dir)
    index = out_dir / "index.html"
    with atomic_path(index) as temporary:
        temporary.write_text(page, encoding="utf-8")
    return index
