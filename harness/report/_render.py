"""HTML for a validated report model (schema in :mod:`harness.report`)."""

from __future__ import annotations

import html
import math
import numbers
import re
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np
from PIL import Image

from harness.report._model import flatten_metrics, is_number, scene_id
from harness.report.viewer import VIEWER_CSS, content_security_policy, viewer_block, viewer_script

#: Significant digits of a formatted float: enough to compare metrics, few enough to read a column.
SIGNIFICANT_DIGITS = 4
#: Floats smaller in magnitude than this (but not zero), or at least :data:`LARGE`, are shown in e-notation,
#: where fixed notation would need many zeros.
SMALL = 1e-4
LARGE = 1e6
#: Images at most this wide are pixel art (e.g. 160×120 renders): they are enlarged to fill their grid
#: cell (about 300 px in a 1280 px window) and drawn pixelated, so every pixel stays a sharp square. Wider
#: images are scaled smoothly, since a pixelated downscale would drop rows and columns.
PIXEL_ART_MAX_WIDTH = 256
#: A pixel-art figure outside the image grid is enlarged by the largest integer factor that keeps it at most
#: this wide, so its pixels stay equal squares.
FIGURE_TARGET_WIDTH = 512
#: What a missing value (``None``) is shown as.
MISSING = "–"

_CSS = """
:root { --text: #1f2328; --muted: #57606a; --line: #d0d7de; --soft: #f6f8fa; --accent: #0a58a8; }
* { box-sizing: border-box; }
body { margin: 0; color: var(--text); background: #fff; line-height: 1.5;
  font: 15px/1.5 system-ui, -apple-system, "Segoe UI", Roboto, "Helvetica Neue", Arial, "Liberation Sans",
  "DejaVu Sans", sans-serif; }
.page { max-width: 1320px; margin: 0 auto; padding: 24px 24px 64px; }
header { border-bottom: 2px solid var(--text); padding-bottom: 12px; margin-bottom: 20px; }
h1 { font-size: 28px; line-height: 1.2; margin: 0 0 4px; letter-spacing: -0.01em; }
h2 { font-size: 21px; margin: 36px 0 12px; padding-bottom: 4px; border-bottom: 1px solid var(--line); }
h3 { font-size: 17px; margin: 28px 0 8px; }
h4 { font-size: 15px; margin: 20px 0 6px; }
p { margin: 0 0 10px; max-width: 80ch; }
a { color: var(--accent); text-decoration: none; }
a:hover { text-decoration: underline; }
code { font: 13px/1.4 ui-monospace, "SFMono-Regular", Menlo, Consolas, "DejaVu Sans Mono", monospace;
  overflow-wrap: anywhere; }
.subtitle { color: var(--muted); font-size: 17px; margin: 0; }
.meta { color: var(--muted); font-size: 13px; margin: 6px 0 0; }
nav#contents { background: var(--soft); border: 1px solid var(--line); border-radius: 6px;
  padding: 10px 16px; }
nav#contents h2 { font-size: 13px; text-transform: uppercase; letter-spacing: 0.06em; color: var(--muted);
  border: 0; margin: 0 0 4px; padding: 0; }
nav#contents ol { margin: 0; padding-left: 20px; }
nav#contents > ol { columns: 3 220px; column-gap: 32px; }
nav#contents li { break-inside: avoid; }
nav#contents ol ol { list-style: lower-alpha; }
section.scene { border-top: 1px solid var(--line); margin-top: 28px; }
section.scene:first-of-type { border-top: 0; margin-top: 0; }
.grid { display: grid; grid-template-columns: repeat(var(--cols), minmax(0, 1fr)); gap: 10px 12px;
  margin: 12px 0 16px; }
@media (max-width: 760px) { .grid { grid-template-columns: repeat(2, minmax(0, 1fr)); } }
figure { margin: 0; }
.tile img { display: block; width: 100%; height: auto; border: 1px solid var(--line); background: #000; }
.tile figcaption { display: flex; justify-content: space-between; gap: 8px; font-size: 13px;
  padding: 3px 1px 0; }
.tile .label { font-weight: 600; }
.tile.note { font-size: 13px; color: var(--muted); align-self: center; padding: 0 4px; }
.tile.empty { border: 1px dashed var(--line); color: var(--muted); font-size: 13px; display: flex;
  align-items: center; justify-content: center; min-height: 60px; }
img.px { image-rendering: pixelated; }
.figures { display: flex; flex-wrap: wrap; gap: 16px 24px; margin: 12px 0 16px; align-items: flex-start; }
.figure img { display: block; max-width: 100%; height: auto; border: 1px solid var(--line); }
.figure figcaption { font-size: 13px; color: var(--muted); padding-top: 4px; max-width: 80ch; }
.table-wrap { overflow-x: auto; margin: 8px 0 16px; }
table { border-collapse: collapse; font-size: 13.5px; font-variant-numeric: tabular-nums; }
caption { caption-side: bottom; text-align: left; color: var(--muted); font-size: 13px; padding-top: 6px; }
th, td { padding: 4px 10px; border-bottom: 1px solid var(--line); text-align: left; vertical-align: top; }
thead th { background: var(--soft); border-bottom: 1px solid #8c959f; font-weight: 600; white-space: nowrap; }
tbody + tbody { border-top: 2px solid #8c959f; }
td.num, th.num { text-align: right; white-space: nowrap; }
td.missing { color: var(--muted); }
.best { font-weight: 700; }
table.kv th { background: none; font-weight: 600; white-space: nowrap; border-bottom: 1px solid var(--line); }
dl.glossary { display: grid; grid-template-columns: max-content 1fr; gap: 4px 16px; margin: 8px 0; }
dl.glossary dt { font-weight: 600; }
dl.glossary dd { margin: 0; }
.hint { color: var(--muted); font-size: 13px; }
"""


def format_value(value: Any) -> str:
    """A table cell's text for a scalar (``None``, bool, real number or str).

    ``None`` is :data:`MISSING`; bools are ``yes``/``no``; integers get thousands separators; floats keep
    :data:`SIGNIFICANT_DIGITS` significant digits in fixed notation, or e-notation (``1.235e-4``) below
    :data:`SMALL` or from :data:`LARGE` on; infinities are ``∞``/``-∞``; strings are returned as they are.
    """
    if value is None:
        return MISSING
    if isinstance(value, bool | np.bool_):
        return "yes" if value else "no"
    if isinstance(value, str):
        return value
    if isinstance(value, numbers.Integral):
        return f"{int(value):,}"
    number = float(value)
    if math.isnan(number):
        return "NaN"
    if math.isinf(number):
        return "∞" if number > 0 else "-∞"
    if number == 0:
        return "0"
    magnitude = abs(number)
    if magnitude < SMALL or magnitude >= LARGE:
        mantissa, exponent = f"{number:.{SIGNIFICANT_DIGITS - 1}e}".split("e")
        return f"{mantissa}e{int(exponent)}"
    decimals = max(0, SIGNIFICANT_DIGITS - 1 - math.floor(math.log10(magnitude)))
    return f"{number:,.{decimals}f}"


def render_html(model: Mapping[str, Any], out_dir: Path) -> str:
    """The complete page for a model that :func:`harness.report.validate_model` accepted for ``out_dir``."""
    return _Page(model, out_dir).html()


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _href(path: str) -> str:
    return _e(quote(path, safe="/"))


def _paragraphs(text: str) -> str:
    blocks = [" ".join(block.split()) for block in re.split(r"\n\s*\n", text)]
    return "".join(f"<p>{_e(block)}</p>\n" for block in blocks if block)


def _numeric(values: Sequence[Any]) -> bool:
    """Whether a column is right-aligned: all its values are numbers or missing."""
    return all(is_number(value) or value is None for value in values)


def _cell(value: Any, *, numeric: bool, emphasise: bool = False, anchor: str | None = None) -> str:
    text = _e(format_value(value))
    if emphasise:
        text = f'<span class="best">{text}</span>'
    if anchor is not None:
        text = f'<a href="#{_e(anchor)}">{text}</a>'
    classes = " ".join(name for name, wanted in (("num", numeric), ("missing", value is None)) if wanted)
    return f'<td class="{classes}">{text}</td>' if classes else f"<td>{text}</td>"


class _Page:
    def __init__(self, model: Mapping[str, Any], out_dir: Path):
        self.model = model
        self.out_dir = out_dir
        self.metric_info: Mapping[str, Mapping[str, str]] = model.get("metrics", {})
        # (id, title, children) of each top-level section, in page order, for the table of contents.
        self.toc: list[tuple[str, str, list[tuple[str, str]]]] = []

    def html(self) -> str:
        model = self.model
        body = []
        if "summary" in model:
            body.append(self.section("summary", "Summary", self.table(model["summary"])))
        if model.get("scenes"):
            body.append(self.scenes(model["scenes"]))
        for section in model.get("sections", []):
            body.append(self.section(section["id"], section["title"], self.content(section)))
        if any("description" in info for info in self.metric_info.values()):
            body.append(self.section("metrics", "Metrics", self.glossary()))
        if "reference_set" in model:
            body.append(
                self.section("reference-set", "Reference set", self.reference_set(model["reference_set"]))
            )
        if model.get("environment"):
            body.append(self.section("environment", "Environment", self.key_values(model["environment"])))
        title = _e(model["title"])
        header = [f"<h1>{title}</h1>"]
        if model.get("subtitle"):
            header.append(f'<p class="subtitle">{_e(model["subtitle"])}</p>')
        if "generated" in model:
            generated = _e(model["generated"])
            header.append(f'<p class="meta">Generated <time datetime="{generated}">{generated}</time></p>')
        intro = _paragraphs(model.get("intro", ""))
        # Nothing may load from outside the report folder (the policy turns any such request into a console
        # error); scripts run only on a page with viewers: theirs, and their data files beside the page.
        viewers = any("viewer" in scene for scene in model.get("scenes", []))
        style = _CSS + (VIEWER_CSS if viewers else "")
        script = f"<script>{viewer_script()}</script>\n" if viewers else ""
        return (
            "<!DOCTYPE html>\n"
            '<html lang="en">\n<head>\n<meta charset="utf-8">\n'
            '<meta name="viewport" content="width=device-width, initial-scale=1">\n'
            f'<meta http-equiv="Content-Security-Policy" content="{content_security_policy(scripts=viewers)}">\n'
            f'<title>{title}</title>\n<style>{style}</style>\n</head>\n<body>\n<div class="page">\n'
            f"<header>\n{''.join(header)}\n</header>\n{intro}{self.contents()}<main>\n"
            + "".join(body)
            + "</main>\n</div>\n"
            + script
            + "</body>\n</html>\n"
        )

    def section(
        self, identifier: str, title: str, content: str, children: list[tuple[str, str]] | None = None
    ) -> str:
        self.toc.append((identifier, title, children or []))
        return f'<section id="{_e(identifier)}">\n<h2>{_e(title)}</h2>\n{content}</section>\n'

    def contents(self) -> str:
        if not self.toc:
            return ""
        items = []
        for identifier, title, children in self.toc:
            nested = "".join(f'<li><a href="#{_e(i)}">{_e(t)}</a></li>' for i, t in children)
            nested = f"<ol>{nested}</ol>" if nested else ""
            items.append(f'<li><a href="#{_e(identifier)}">{_e(title)}</a>{nested}</li>\n')
        listing = "".join(items)
        return f'<nav id="contents" aria-label="Contents">\n<h2>Contents</h2>\n<ol>\n{listing}</ol></nav>\n'

    def content(self, owner: Mapping[str, Any]) -> str:
        parts = [_paragraphs(owner.get("text", ""))]
        figures = owner.get("figures", [])
        if figures:
            parts.append('<div class="figures">\n')
            for index, figure in enumerate(figures, start=1):
                caption = figure.get("caption", "")
                alt = figure.get("alt") or caption or f"Figure {index}"
                parts.append(f'<figure class="figure">{self.figure_image(figure["png"], alt)}')
                if caption:
                    parts.append(f"<figcaption>{_e(caption)}</figcaption>")
                parts.append("</figure>\n")
            parts.append("</div>\n")
        parts.extend(self.table(table) for table in owner.get("tables", []))
        return "".join(parts)

    def image_size(self, path: str) -> tuple[int, int]:
        with Image.open(self.out_dir / path) as image:
            return image.size

    def tile_image(self, path: str, alt: str) -> str:
        width, height = self.image_size(path)
        pixelated = ' class="px"' if width <= PIXEL_ART_MAX_WIDTH else ""
        return f'<img src="{_href(path)}" alt="{_e(alt)}" width="{width}" height="{height}"{pixelated}>'

    def figure_image(self, path: str, alt: str) -> str:
        width, height = self.image_size(path)
        scale = max(1, FIGURE_TARGET_WIDTH // width) if width <= PIXEL_ART_MAX_WIDTH else 1
        pixelated = ' class="px"' if scale > 1 else ""
        return (
            f'<img src="{_href(path)}" alt="{_e(alt)}" width="{width * scale}" height="{height * scale}"'
            f"{pixelated}>"
        )

    def scenes(self, scenes: Sequence[Mapping[str, Any]]) -> str:
        parts = []
        children = []
        for scene in scenes:
            identifier = scene_id(scene["name"])
            children.append((identifier, scene["name"]))
            parts.append(f'<section id="{identifier}" class="scene">\n<h3>{_e(scene["name"])}</h3>\n')
            if scene.get("description"):
                parts.append(_paragraphs(scene["description"]))
            if "reference" in scene:
                parts.append(self.image_grid(scene))
            if "viewer" in scene:
                parts.append(viewer_block(scene["viewer"], f"{scene['name']}: viewer"))
            parts.append(self.metric_table(scene))
            parts.append(self.content(scene))
            parts.append("</section>\n")
        return self.section("scenes", self.model.get("scenes_title", "Scenes"), "".join(parts), children)

    def image_grid(self, scene: Mapping[str, Any]) -> str:
        name = scene["name"]
        renders = scene.get("renders", [])
        tiles = [self.tile("Reference", scene["reference"], f"{name}: reference (Mitsuba)")]
        tiles += [self.tile(r["label"], r, f"{name}: {r['label']} shading") for r in renders]
        if any("heatmap_png" in render for render in renders):
            note = scene.get("heatmap_caption") or "Error heat maps (render against reference)"
            tiles.append(f'<div class="tile note">{_e(note)}</div>')
            for render in renders:
                if "heatmap_png" in render:
                    alt = f"{name}: error heat map of {render['label']} shading"
                    image = self.tile_image(render["heatmap_png"], alt)
                    label = f'<span class="label">{_e(render["label"])} error</span>'
                    tiles.append(f'<figure class="tile">{image}<figcaption>{label}</figcaption></figure>')
                else:
                    tiles.append('<div class="tile empty">no heat map</div>')
        return f'<div class="grid" style="--cols: {1 + len(renders)}">\n' + "\n".join(tiles) + "\n</div>\n"

    def tile(self, label: str, images: Mapping[str, str], alt: str) -> str:
        image = self.tile_image(images["png"], alt)
        caption = f'<span class="label">{_e(label)}</span>'
        if "exr" in images:
            exr = _href(images["exr"])
            image = f'<a href="{exr}" title="Open the EXR">{image}</a>'
            caption += f'<a href="{exr}">EXR</a>'
        return f'<figure class="tile">{image}<figcaption>{caption}</figcaption></figure>'

    def metric_table(self, scene: Mapping[str, Any]) -> str:
        """One table for the scene: a group of rows per mask, a row per render, a column per metric."""
        rows: dict[str, list[tuple[str, int, dict[str, Any]]]] = {}
        columns: dict[str, None] = {}
        for render in scene.get("renders", []):
            for mask, row in render.get("metrics", {}).items():
                flat = flatten_metrics(row)
                columns.update(dict.fromkeys(flat))
                rows.setdefault(mask, []).append((render["label"], int(row["count"]), flat))
        if not rows:
            return ""
        head = ["<th>Mask</th>", '<th class="num">Pixels</th>', "<th>Shading</th>"]
        numeric = {
            column: _numeric([flat.get(column) for entries in rows.values() for _, _, flat in entries])
            for column in columns
        }
        head += [self.metric_header(column, numeric=numeric[column]) for column in columns]
        groups = []
        for mask, entries in rows.items():
            best = {
                column: self.best(column, [flat.get(column) for _, _, flat in entries]) for column in columns
            }
            shared_count = len({count for _, count, _ in entries}) == 1
            span = f' rowspan="{len(entries)}"' if len(entries) > 1 else ""
            lines = []
            for index, (label, count, flat) in enumerate(entries):
                cells = []
                if index == 0:
                    cells.append(f"<th{span}>{_e(mask)}</th>")
                if not shared_count:
                    cells.append(f'<td class="num">{format_value(count)}</td>')
                elif index == 0:
                    cells.append(f'<td class="num"{span}>{format_value(count)}</td>')
                cells.append(f"<td>{_e(label)}</td>")
                for column in columns:
                    value = flat.get(column)
                    emphasise = best[column] is not None and value == best[column]
                    cells.append(_cell(value, numeric=numeric[column], emphasise=emphasise))
                lines.append("<tr>" + "".join(cells) + "</tr>")
            groups.append("<tbody>\n" + "\n".join(lines) + "\n</tbody>\n")
        hint = ""
        if any(self.metric_info.get(column, {}).get("better") for column in columns):
            hint = (
                "<caption>Bold: the best shading per mask, for the metrics marked ↓ (lower is better) or ↑ "
                f"(higher is better). {MISSING}: not defined for this mask.</caption>"
            )
        return (
            f'<h4>Metrics of {_e(scene["name"])} per mask</h4>\n<div class="table-wrap"><table>{hint}\n'
            f"<thead><tr>{''.join(head)}</tr></thead>\n{''.join(groups)}</table></div>\n"
        )

    def metric_header(self, column: str, *, numeric: bool) -> str:
        info = self.metric_info.get(column, {})
        arrow = {"lower": " ↓", "higher": " ↑"}.get(info.get("better", ""), "")
        title = f' title="{_e(info["description"])}"' if info.get("description") else ""
        align = ' class="num"' if numeric else ""
        return f"<th{align}{title}>{_e(info.get('label', column))}{arrow}</th>"

    def best(self, column: str, values: Iterable[Any]) -> float | None:
        """The best numeric value of a column in one mask group; None without a direction or a choice."""
        better = self.metric_info.get(column, {}).get("better")
        numbers = [float(value) for value in values if is_number(value) and not math.isnan(value)]
        if better is None or len(numbers) < 2:
            return None
        return min(numbers) if better == "lower" else max(numbers)

    def table(self, table: Mapping[str, Any]) -> str:
        columns, rows = table["columns"], table["rows"]
        numeric = [_numeric([row[i] for row in rows]) for i in range(len(columns))]
        head = "".join(
            f'<th class="num">{_e(column)}</th>' if numeric[i] else f"<th>{_e(column)}</th>"
            for i, column in enumerate(columns)
        )
        links = table.get("links", [None] * len(rows))
        body = "\n".join(
            "<tr>" + "".join(_cell(value, numeric=numeric[i], anchor=link if i == 0 else None)
                             for i, value in enumerate(row)) + "</tr>"
            for row, link in zip(rows, links, strict=True)
        )
        title = f"<h4>{_e(table['title'])}</h4>\n" if table.get("title") else ""
        caption = f"<caption>{_e(table['caption'])}</caption>" if table.get("caption") else ""
        return (
            f'{title}<div class="table-wrap"><table>{caption}\n<thead><tr>{head}</tr></thead>\n'
            f"<tbody>\n{body}\n</tbody></table></div>\n"
        )

    def key_values(self, values: Mapping[str, Any]) -> str:
        rows = []
        for key, value in values.items():
            shown = f"<code>{_e(value)}</code>" if isinstance(value, str) else _e(format_value(value))
            rows.append(f'<tr><th scope="row">{_e(key)}</th><td>{shown}</td></tr>')
        return '<div class="table-wrap"><table class="kv">\n' + "\n".join(rows) + "\n</table></div>\n"

    def reference_set(self, reference: Mapping[str, Any]) -> str:
        manifest = reference["manifest"]
        rows = [
            ("Path", f"<code>{_e(reference['path'])}</code>"),
            ("Manifest", f'<a href="{_href(manifest)}"><code>{_e(manifest)}</code></a>'),
        ]
        if "manifest_sha256" in reference:
            rows.append(("Manifest SHA-256", f"<code>{_e(reference['manifest_sha256'])}</code>"))
        if "items" in reference:
            rows.append(("Items", _e(format_value(reference["items"]))))
        table = "\n".join(f'<tr><th scope="row">{key}</th><td>{value}</td></tr>' for key, value in rows)
        description = _paragraphs(reference.get("description", ""))
        return f'{description}<div class="table-wrap"><table class="kv">\n{table}\n</table></div>\n'

    def glossary(self) -> str:
        entries = []
        for name, info in self.metric_info.items():
            if "description" not in info:
                continue
            better = {"lower": " Lower is better.", "higher": " Higher is better."}.get(
                info.get("better", ""), ""
            )
            label = _e(info.get("label", name))
            code = f" <code>{_e(name)}</code>" if info.get("label", name) != name else ""
            entries.append(f"<dt>{label}{code}</dt><dd>{_e(info['description'])}{better}</dd>")
        return '<dl class="glossary">\n' + "\n".join(entries) + "\n</dl>\n"
