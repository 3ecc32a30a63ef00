"""The interactive image viewer: linear image layers, AOVs and masks written beside a page, and the page's block.

A viewer shows a set of same-sized layers (the first is the reference) on one canvas: A/B flip, a split,
exposure and display (sRGB, linear, false colour), error views (``|Δ|`` and relative error computed in the
page for any pair, precomputed maps such as FLIP against the first layer), masks, nearest-neighbour zoom and a
pixel readout with the AOVs. Its data are the linear values themselves (float16 or float32, base64), in one
script file per viewer, ``viewer-data/<key>.js``: a page opened from ``file://`` may not ``fetch`` a local file
but may load a script beside it, and the page loads each viewer's file only when the viewer comes into view.

:func:`write_viewer_data` writes a viewer's file and returns its *spec* (JSON-serialisable, the report model's
``scene.viewer``); :func:`viewer_block` is the HTML of one viewer for a spec; a page that holds any needs
:data:`VIEWER_CSS`, :func:`viewer_script` at the end of its body and :func:`content_security_policy`.
"""

from __future__ import annotations

import base64
import hashlib
import html
import json
import re
from collections.abc import Mapping, Sequence
from importlib import resources
from pathlib import Path
from typing import Any
from urllib.parse import quote

import numpy as np

from harness.atomic import atomic_path
from harness.metrics.pixelwise import REL_FLOOR

#: The folder, inside the page's folder, of the viewers' data files.
DATA_FOLDER = "viewer-data"
#: The sample types a viewer's data may be stored in (little-endian); float16 halves the files and keeps three
#: significant digits, float32 keeps every bit of a float32 render.
DTYPES = ("float16", "float32")
_NUMPY_DTYPES = {"float16": np.dtype("<f2"), "float32": np.dtype("<f4")}
#: A viewer key names its data file and its element: letters, digits, ``_`` and ``-``.
_KEY = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")
#: The order of an AOV's components in the readout (``ambient.R``, ``normal.X``, ...); others follow by name.
_COMPONENT_ORDER = ("R", "G", "B", "A", "X", "Y", "Z")
#: The policy of a page without a viewer: nothing may load from outside the report folder, and no script runs.
_BASE_POLICY = "default-src 'none'; img-src 'self'; style-src 'unsafe-inline'"

VIEWER_CSS = """
.viewer { border: 1px solid var(--line); border-radius: 6px; padding: 8px 10px; margin: 12px 0 16px; }
.viewer-controls { display: flex; flex-wrap: wrap; gap: 6px 14px; align-items: center; font-size: 13px; }
.viewer-controls input[type=number] { width: 4.5em; }
.viewer-stage { display: flex; flex-wrap: wrap; gap: 12px; margin-top: 8px; align-items: flex-start; }
.viewer-canvas { display: block; background: #202020; cursor: crosshair; max-width: 100%; touch-action: none; }
.viewer-scale { font-size: 12px; color: var(--muted); margin-top: 4px; }
.viewer-scale canvas { display: block; width: 256px; height: 12px; border: 1px solid var(--line); }
.viewer-scale .ticks { display: flex; justify-content: space-between; width: 256px; }
table.viewer-readout { font-size: 12.5px; min-width: 300px; }
table.viewer-readout th { background: none; font-weight: 600; white-space: nowrap; }
.viewer[data-state=pending] .viewer-canvas, .viewer[data-state=loading] .viewer-canvas { opacity: 0.4; }
"""


def write_viewer_data(
    out_dir: str | Path,
    key: str,
    layers: Mapping[str, np.ndarray],
    *,
    aovs: Mapping[str, np.ndarray] | None = None,
    masks: Mapping[str, np.ndarray] | None = None,
    error_maps: Mapping[str, Mapping[str, np.ndarray]] | None = None,
    dtype: str = "float16",
) -> dict[str, Any]:
    """Write ``out_dir/viewer-data/<key>.js`` (atomically) and return the viewer's spec.

    Parameters
    ----------
    out_dir
        The page's folder (it must exist); the spec's ``data`` path is relative to it.
    key
        Names the file and the viewer (letters, digits, ``_``, ``-``), unique on a page.
    layers
        Label -> ``(H, W, 3)`` linear RGB, in the order the viewer offers them; the first is the reference.
    aovs
        The reference's channels, as :func:`harness.imageio.read_image` returns them (``ambient.R``,
        ``depth``, ...): ``(H, W)`` each, grouped by the name before the dot in the readout.
    masks
        Mask name -> boolean ``(H, W)`` (:func:`harness.metrics.standard_masks`), stored one bit a pixel.
    error_maps
        Layer label (not the first) -> {kind (e.g. ``"flip"``) -> ``(H, W)`` map against the first layer}.
    dtype
        One of :data:`DTYPES`; values beyond float16's range (65504) are stored as infinities.

    Raises
    ------
    ValueError
        For a bad key, dtype, label or name, an array of the wrong shape or type; the message names the
        argument and entry, e.g. ``layers['flat']: ...``. Nothing is written then.
    """
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ValueError(f"out_dir: {out_dir} is not a directory")
    if not isinstance(key, str) or not _KEY.fullmatch(key):
        raise ValueError(f"key: must match {_KEY.pattern} (it names the data file), got {key!r}")
    if dtype not in DTYPES:
        raise ValueError(f"dtype: must be one of {DTYPES}, got {dtype!r}")
    height, width = _layers_shape(layers)
    aovs, masks, error_maps = aovs or {}, masks or {}, error_maps or {}
    groups = _aov_groups(aovs, (height, width))
    for name, mask in masks.items():
        _name(name, "masks")
        mask = np.asarray(mask)
        if mask.dtype != np.bool_ or mask.shape != (height, width):
            raise ValueError(f"masks[{name!r}]: must be a boolean ({height}, {width}) array, "
                             f"got {mask.dtype} {mask.shape}")
    labels = list(layers)
    for label, maps in error_maps.items():
        if label not in labels[1:]:
            raise ValueError(f"error_maps[{label!r}]: names no layer but the first; the layers are {labels}")
        for kind, pixel_map in maps.items():
            _name(kind, f"error_maps[{label!r}]")
            _plane(pixel_map, f"error_maps[{label!r}][{kind!r}]", (height, width))
    payload = {
        "width": width,
        "height": height,
        "dtype": dtype,
        "layers": {label: _encode(image, dtype) for label, image in layers.items()},
        "aovs": [{"name": name, "components": components,
                  "data": _encode(np.stack([aovs[channel] for channel in channels], axis=-1), dtype)}
                 for name, (components, channels) in groups.items()],
        "masks": {name: _bits(mask) for name, mask in masks.items()},
        "errors": {label: {kind: _encode(pixel_map, dtype) for kind, pixel_map in maps.items()}
                   for label, maps in error_maps.items()},
    }
    data = f"{DATA_FOLDER}/{key}.js"
    (out_dir / DATA_FOLDER).mkdir(exist_ok=True)
    # A script, not a JSON file, since a page from file:// may load scripts beside it but not fetch files.
    script = ("window.harnessViewerData = window.harnessViewerData || {};\n"
              f"window.harnessViewerData[{json.dumps(key)}] = {json.dumps(payload, separators=(',', ':'))};\n")
    with atomic_path(out_dir / data) as temporary:
        temporary.write_text(script, encoding="utf-8")
    return {
        "key": key,
        "data": data,
        "width": width,
        "height": height,
        "layers": labels,
        "aovs": list(groups),
        "masks": list(masks),
        "errors": {label: list(maps) for label, maps in error_maps.items()},
        "rel_floor": REL_FLOOR,
    }


def viewer_block(spec: Mapping[str, Any], title: str) -> str:
    """The HTML of one viewer (controls, canvas, colour scale, readout) for a spec of :func:`write_viewer_data`;
    ``title`` names it for assistive technology."""
    def options(pairs: Sequence[tuple[str, str]], selected: str = "") -> str:
        return "".join(f'<option value="{_e(value)}"{" selected" if value == selected else ""}>{_e(text)}</option>'
                       for value, text in pairs)

    layers = [(label, label) for label in spec["layers"]]
    second = spec["layers"][1] if len(spec["layers"]) > 1 else spec["layers"][0]
    kinds = sorted({kind for maps in spec["errors"].values() for kind in maps})
    views = [("image", "image"), ("abs", "|Δ| error"), ("rel", "relative error")]
    views += [(f"map:{kind}", f"{kind} map (against {spec['layers'][0]})") for kind in kinds]
    masks = [("", "all pixels")] + [(name, name) for name in spec["masks"]]
    scale = 1 if spec["width"] >= 480 else max(1, 640 // spec["width"])
    attributes = {
        "data-viewer": spec["key"],
        "data-src": quote(spec["data"], safe="/"),
        "data-width": spec["width"],
        "data-height": spec["height"],
        "data-rel-floor": spec["rel_floor"],
        "data-state": "pending",
    }
    opened = " ".join(f'{name}="{_e(value)}"' for name, value in attributes.items())
    return (
        f'<div class="viewer" {opened} role="group" aria-label="{_e(title)}">\n'
        '<div class="viewer-controls">'
        f'<label>A <select data-control="a">{options(layers, spec["layers"][0])}</select></label>'
        f'<label>B <select data-control="b">{options(layers, second)}</select></label>'
        '<label>show <select data-control="mode">'
        f'{options([("a", "A"), ("b", "B"), ("split", "split: A | B")], "a")}</select></label>'
        '<button type="button" data-control="flip" title="Or click the image, or press F">flip A/B</button>'
        '<label>split <input type="range" data-control="split" min="0" max="1" step="0.001" value="0.5">'
        "</label>"
        f'<label>view <select data-control="view">{options(views, "image")}</select></label>'
        '<label>display <select data-control="display">'
        f'{options([("srgb", "sRGB-encoded"), ("linear", "linear"), ("false", "false colour")], "srgb")}'
        "</select></label>"
        '<label>exposure <input type="number" data-control="stops" step="0.5" value="0"> stops</label>'
        f'<label>mask <select data-control="mask">{options(masks, "")}</select></label>'
        '<button type="button" data-control="zoom-in" title="Or the mouse wheel, or +">zoom +</button>'
        '<button type="button" data-control="zoom-out" title="Or -">zoom −</button>'
        '<button type="button" data-control="fit" title="Or 0">fit</button>'
        "</div>\n"
        '<div class="viewer-stage"><div>'
        f'<canvas class="viewer-canvas" width="{spec["width"] * scale}" height="{spec["height"] * scale}" '
        f'tabindex="0" aria-label="{_e(title)}: drag to pan, wheel to zoom, click to flip"></canvas>'
        '<div class="viewer-scale" aria-live="polite">loads when shown</div></div>'
        '<table class="viewer-readout" aria-live="polite"><tbody><tr><td>Point at a pixel to read its values.'
        "</td></tr></tbody></table></div>\n"
        "</div>\n"
    )


def viewer_script() -> str:
    """The viewers' code, for one inline ``<script>`` at the end of the page's body (after every viewer)."""
    return resources.files("harness.report").joinpath("viewer.js").read_text(encoding="utf-8")


def content_security_policy(*, scripts: bool) -> str:
    """The page's policy: nothing from outside its folder; with ``scripts``, the viewers' inline script (by its
    hash) and scripts from its folder (the data files) run too."""
    if not scripts:
        return _BASE_POLICY
    digest = base64.b64encode(hashlib.sha256(viewer_script().encode("utf-8")).digest()).decode("ascii")
    return f"{_BASE_POLICY}; script-src 'self' 'sha256-{digest}'"


def _e(text: Any) -> str:
    return html.escape(str(text), quote=True)


def _name(name: Any, where: str) -> None:
    if not isinstance(name, str) or not name.strip():
        raise ValueError(f"{where}: every name must be a non-empty str, got {name!r}")


def _layers_shape(layers: Mapping[str, np.ndarray]) -> tuple[int, int]:
    if not isinstance(layers, Mapping) or not layers:
        raise ValueError("layers: must be a non-empty dict of label -> (H, W, 3) image, the reference first")
    shape = None
    for label, image in layers.items():
        _name(label, "layers")
        image = np.asarray(image)
        where = f"layers[{label!r}]"
        if image.ndim != 3 or image.shape[2] != 3 or not np.issubdtype(image.dtype, np.floating):
            raise ValueError(f"{where}: must be a float (H, W, 3) linear RGB image, got {image.dtype} {image.shape}")
        if shape is None:
            shape = image.shape[:2]
            if min(shape) == 0:
                raise ValueError(f"{where}: is empty ({image.shape})")
        elif image.shape[:2] != shape:
            raise ValueError(f"{where}: is {image.shape[:2]}, the first layer is {shape}; the layers must match")
    return int(shape[0]), int(shape[1])


def _plane(values: Any, where: str, shape: tuple[int, int]) -> None:
    values = np.asarray(values)
    if values.shape != shape or not (np.issubdtype(values.dtype, np.floating) or
                                     np.issubdtype(values.dtype, np.integer)):
        raise ValueError(f"{where}: must be a numeric {shape} array, got {values.dtype} {values.shape}")


def _aov_groups(aovs: Mapping[str, np.ndarray], shape: tuple[int, int]) -> dict[str, tuple[list[str], list[str]]]:
    """AOV name -> (its components, their channel names): ``ambient.R/G/B`` -> ``ambient`` (R, G, B)."""
    groups: dict[str, dict[str, str]] = {}
    for channel, values in aovs.items():
        _name(channel, "aovs")
        _plane(values, f"aovs[{channel!r}]", shape)
        name, _, component = channel.partition(".")
        groups.setdefault(name, {})[component] = channel

    def order(component: str) -> tuple[int, str]:
        return (_COMPONENT_ORDER.index(component) if component in _COMPONENT_ORDER else len(_COMPONENT_ORDER),
                component)

    ordered = {name: sorted(parts, key=order) for name, parts in groups.items()}
    return {name: (components, [groups[name][c] for c in components]) for name, components in ordered.items()}


def _encode(values: np.ndarray, dtype: str) -> str:
    """Row-major little-endian samples, base64 (interleaved channels for an (H, W, C) array)."""
    with np.errstate(over="ignore"):  # beyond float16's range: stored as infinity, as documented
        samples = np.ascontiguousarray(np.asarray(values, dtype=np.float64).astype(_NUMPY_DTYPES[dtype]))
    return base64.b64encode(samples.tobytes()).decode("ascii")


def _bits(mask: np.ndarray) -> str:
    """A boolean (H, W) mask, one bit a pixel in row-major order (pixel i is bit i % 8 of byte i // 8), base64."""
    return base64.b64encode(np.packbits(np.asarray(mask).ravel(), bitorder="little").tobytes()).decode("ascii")
