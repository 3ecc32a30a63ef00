"""Per-pixel error maps, written as float EXR (for analysis) and as a colour-mapped PNG with a colour bar."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import numpy as np

from harness.imageio import write_exr
from harness.metrics import perceptual, pixelwise
from harness.metrics._core import evaluate
from harness.metrics.compare import metric_options

# kind -> (prepare function, colour-bar label); each map is the one ``full=True`` of that metric returns.
_KINDS = {
    "abs": (pixelwise.PREPARE["mean_abs"], "|test − reference|  (linear radiance, mean over channels)"),
    "rel": (
        pixelwise.PREPARE["mean_rel"],
        "|test − reference| / max(|reference|, floor)  (ratio, mean over channels)",
    ),
    "flip": (perceptual.PREPARE["flip"], "LDR-FLIP error  (0 = identical, 1 = maximal)"),
}
#: The kinds :func:`error_map` knows, in the order :func:`write_error_maps` writes them.
ERROR_MAP_KINDS = tuple(_KINDS)


def error_map(image_true: np.ndarray, image_test: np.ndarray, kind: str = "abs", **options: Any) -> np.ndarray:
    """``(H, W)`` float64 per-pixel error.

    Parameters
    ----------
    image_true, image_test : ndarray
        Reference and test images (``"flip"``: ``(H, W, 3)`` linear RGB).
    kind : {"abs", "rel", "flip"}
        ``"abs"``: channel-mean absolute error (the map of :func:`~harness.metrics.pixelwise.mean_abs`);
        ``"rel"``: channel-mean relative error (of :func:`~harness.metrics.pixelwise.mean_rel`);
        ``"flip"``: the LDR-FLIP error map (of :func:`~harness.metrics.perceptual.flip`).
    **options
        Options of that metric (``rel_floor`` for ``"rel"``; ``exposure``, ``ppd`` for ``"flip"``).

    Raises
    ------
    ValueError
        For an unknown ``kind``, an option the kind does not take, or invalid images.
    """
    if kind not in _KINDS:
        raise ValueError(f"kind must be one of {ERROR_MAP_KINDS}, got {kind!r}")
    prepare = _KINDS[kind][0]
    unknown = sorted(set(options) - set(metric_options(prepare)))
    if unknown:
        raise ValueError(f"options {unknown} do not apply to kind={kind!r}")
    _, pixel_map = evaluate(prepare, image_true, image_test, mask=None, full=True, **options)
    return pixel_map


#: The PNG figure: its resolution, the height of the map in it, and the widest it may be. A figure sized by the
#: map's aspect alone asked matplotlib for 1.2 million pixels across (4.96 GiB) for a 16384 x 8 map; capped,
#: every figure fits in FIGURE_DPI × FIGURE_MAX_WIDTH_IN = 1800 x 660 pixels whatever the aspect ratio.
FIGURE_DPI = 150
FIGURE_MAP_HEIGHT_IN = 4.0
FIGURE_MAX_WIDTH_IN = 12.0
#: Room for the colour bar and the title around the map, in inches.
_BAR_WIDTH_IN, _TITLE_HEIGHT_IN = 1.6, 0.4
#: Space around the map, and the colour bar's thickness (its ticks and label take the rest of its width).
_MARGIN_IN, _BAR_THICKNESS_IN = 0.1, 0.2
#: Map pixels the PNG shows along a side at most (the figure holds no more); larger maps are reduced by block
#: maxima, so that a single bad pixel still shows. The EXR keeps every pixel.
MAX_SHOWN_SIDE = 1200


def shown_map(pixel_map: np.ndarray, max_side: int = MAX_SHOWN_SIDE) -> np.ndarray:
    """``pixel_map`` reduced to at most ``max_side`` pixels per side by the maximum of each square block (one
    block size for both axes keeps the aspect ratio)."""
    height, width = pixel_map.shape
    block = -(-max(height, width) // max_side)  # ceiling division
    if block == 1:
        return pixel_map
    padded = np.pad(pixel_map, ((0, -height % block), (0, -width % block)), constant_values=-np.inf)
    return padded.reshape(padded.shape[0] // block, block, padded.shape[1] // block, block).max(axis=(1, 3))


def _write_heat_map(path: Path, pixel_map: np.ndarray, *, label: str, title: str, vmax: float) -> None:
    # matplotlib takes most of a second to import: only writing a map needs it, not every compare.
    from harness.figures import figure as new_figure
    from harness.figures import save_figure

    pixel_map = shown_map(pixel_map)
    height, width = pixel_map.shape
    map_width = min(FIGURE_MAP_HEIGHT_IN * width / height, FIGURE_MAX_WIDTH_IN - _BAR_WIDTH_IN)
    width_in, height_in = map_width + _BAR_WIDTH_IN, FIGURE_MAP_HEIGHT_IN + _TITLE_HEIGHT_IN
    # Axes placed by hand, in inches: a layout engine would take most of the time of a small figure (half of a
    # failing validate case's, which writes six).
    figure = new_figure((width_in, height_in), dpi=FIGURE_DPI, layout="none")
    margin = _MARGIN_IN
    axes = figure.add_axes((margin / width_in, margin / height_in, (map_width - 2 * margin) / width_in,
                            (FIGURE_MAP_HEIGHT_IN - 2 * margin) / height_in))
    shown = axes.imshow(pixel_map, cmap="magma", vmin=0.0, vmax=vmax, interpolation="nearest")
    axes.set_title(title)
    axes.set_axis_off()
    bar = figure.add_axes((map_width / width_in, 2 * margin / height_in, _BAR_THICKNESS_IN / width_in,
                           (FIGURE_MAP_HEIGHT_IN - 4 * margin) / height_in))
    figure.colorbar(shown, cax=bar, label=label)
    save_figure(figure, path)


def write_error_maps(
    out_dir: str | os.PathLike,
    name: str,
    image_true: np.ndarray,
    image_test: np.ndarray,
    *,
    kinds: tuple[str, ...] = ERROR_MAP_KINDS,
) -> dict[str, dict[str, Path]]:
    """Write ``<name>_<kind>_error.exr`` (one float channel ``Y``) and ``<name>_<kind>_error.png`` per kind.

    The PNG shows the map with the magma colour map from 0 (black) to the map's maximum (``"flip"``: to 1) and
    a labelled colour bar, at most :data:`FIGURE_MAX_WIDTH_IN` wide whatever the map's aspect ratio (a map of
    more than :data:`MAX_SHOWN_SIDE` pixels a side is shown by its block maxima). Every file is written
    atomically; ``out_dir`` is created if needed.

    Parameters
    ----------
    out_dir
        Directory for the files.
    name
        File-name stem, e.g. ``"phong_vs_reference"``.
    image_true, image_test : ndarray
        As for :func:`error_map`, with default options.
    kinds
        Which maps to write (see :data:`ERROR_MAP_KINDS`).

    Returns
    -------
    dict
        kind -> ``{"exr": path, "png": path}``.

    Raises
    ------
    ValueError
        For a ``name`` that is empty or contains a path separator, an unknown kind, or invalid images.
    """
    if not name or os.sep in name or (os.altsep and os.altsep in name):
        raise ValueError(f"name must be a non-empty file-name stem without path separators, got {name!r}")
    unknown = [kind for kind in kinds if kind not in _KINDS]
    if unknown:
        raise ValueError(f"kinds: unknown {unknown}; choose from {ERROR_MAP_KINDS}")
    directory = Path(out_dir)
    directory.mkdir(parents=True, exist_ok=True)
    written = {}
    for kind in kinds:
        pixel_map = error_map(image_true, image_test, kind)
        exr_path = directory / f"{name}_{kind}_error.exr"
        png_path = directory / f"{name}_{kind}_error.png"
        write_exr(exr_path, {"Y": pixel_map.astype(np.float32)})
        peak = float(pixel_map.max())
        # An all-zero map still needs a non-degenerate colour range.
        vmax = 1.0 if kind == "flip" or peak == 0.0 else peak
        _write_heat_map(png_path, pixel_map, label=_KINDS[kind][1], title=f"{name}: {kind} error", vmax=vmax)
        written[kind] = {"exr": exr_path, "png": png_path}
    return written
