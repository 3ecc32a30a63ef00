"""Mach bands: how much a shading's intensity kinks at polygon edges, physically and as perceived.

Gouraud shading interpolates intensities linearly inside each triangle, so intensity is continuous across
an edge but its derivative is not; the eye's lateral inhibition exaggerates such a kink into a bright or a
dark band (the seed: Phong shading "greatly reduces the Mach-band effect"). Two measures, both relative to
a reference at the very same pixels, so that the smooth curvature of the true surface does not count:

**Physical** (:func:`edge_crossings`, :func:`gradient_jump`, :func:`value_jump`). Along every image row
and column, take four consecutive pixels ``before, first | second, after`` where ``first`` and
``second`` show two different triangles sharing a vertex (a polygon edge of one surface runs between
them), ``before`` shows the triangle of ``first`` and ``after`` that of ``second``. The one-sided
gradients are ``g_in = I(first) - I(before)`` and ``g_out = I(after) - I(second)``; the *gradient jump*
is ``g_out - g_in`` (intensity per pixel: a second difference across the edge) and the *value jump*
``I(second) - I(first) - (g_in + g_out) / 2`` (the step left after removing the local slope; flat
shading's discontinuity). ``I`` is the Rec. 709 luminance of linear RGB. The artefact at a crossing is
the test's jump minus the reference's jump there.

**Perceptual** (:class:`Viewing`, :func:`band_response`). A centre-surround (difference-of-Gaussians)
filter on CIE lightness L*, a standard model of retinal lateral inhibition (Rodieck & Stone 1965). Its
Gaussian radii are those of parafoveal parvocellular ganglion-cell receptive fields measured by Lee,
Kremers & Yeh (1998, Visual Neuroscience 15:161): centre 2-4 arcmin, surround 5-8 arcmin; the defaults
take the middle, 3 and 6.5 arcmin (radius r of exp(-x²/r²), so σ = r/√2). The centre and surround have
equal weight (a balanced filter), so uniform regions and linear ramps give exactly zero response, as Mach
bands appear only where the luminance gradient changes; the unbalanced part of a real receptive field
passes the lightness error itself, which the ordinary error metrics already report. The viewing
condition is FLIP's default, 67 pixels per degree (a 0.7 m wide 3840-pixel display seen from 0.7 m;
Andersson et al. 2020), giving σ = 2.37 and 5.13 pixels. The *band response* is the filtered lightness
difference test - reference (ΔL*), which by linearity equals the test's filtered response minus the
reference's; it is summarised near polygon edges.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import ndimage

from harness.analysis.polygons import PolygonMap
from harness.figures import figure, save_figure
from harness.jsonio import write_json
from harness.metrics._core import luminance

#: FLIP's default observer: a 0.7 m wide, 3840-pixel display viewed from 0.7 m (Andersson et al. 2020).
PIXELS_PER_DEGREE = 67.0
#: Gaussian radii of parafoveal parvocellular receptive fields, centre 2-4 and surround 5-8 arcmin
#: (Lee, Kremers & Yeh 1998); the middle of each range.
CENTRE_RADIUS_ARCMIN = 3.0
SURROUND_RADIUS_ARCMIN = 6.5
#: Gaussian kernels are cut at this many σ (scipy's default, < 1e-4 of the weight is lost).
_TRUNCATE = 4.0


@dataclass(frozen=True)
class Viewing:
    """Observer for the lateral-inhibition model: pixels per degree and receptive-field radii (arcmin).

    Raises
    ------
    ValueError
        If a value is not positive, or the surround is not wider than the centre.
    """

    pixels_per_degree: float = PIXELS_PER_DEGREE
    centre_arcmin: float = CENTRE_RADIUS_ARCMIN
    surround_arcmin: float = SURROUND_RADIUS_ARCMIN

    def __post_init__(self):
        for name in ("pixels_per_degree", "centre_arcmin", "surround_arcmin"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be a positive number, got {value!r}")
        if self.surround_arcmin <= self.centre_arcmin:
            raise ValueError(f"surround_arcmin: must exceed centre_arcmin ({self.centre_arcmin}), "
                             f"got {self.surround_arcmin}")

    def _sigma_px(self, radius_arcmin: float) -> float:
        return radius_arcmin / 60.0 * self.pixels_per_degree / math.sqrt(2.0)

    @property
    def centre_sigma_px(self) -> float:
        """Standard deviation of the centre Gaussian in pixels."""
        return self._sigma_px(self.centre_arcmin)

    @property
    def surround_sigma_px(self) -> float:
        """Standard deviation of the surround Gaussian in pixels."""
        return self._sigma_px(self.surround_arcmin)

    def to_dict(self) -> dict:
        return {"pixels_per_degree": self.pixels_per_degree, "centre_arcmin": self.centre_arcmin,
                "surround_arcmin": self.surround_arcmin, "centre_sigma_px": self.centre_sigma_px,
                "surround_sigma_px": self.surround_sigma_px}


@dataclass(frozen=True)
class EdgeCrossings:
    """Pixel quadruples ``before, first | second, after`` straddling polygon edges (see the module text).

    The four index arrays are flat indices into ``(H, W)`` images; ``axis`` is 1 for quadruples along a
    row (neighbours in x) and 0 along a column (neighbours in y).
    """

    shape: tuple[int, int]
    before: np.ndarray
    first: np.ndarray
    second: np.ndarray
    after: np.ndarray
    axis: np.ndarray

    def __len__(self) -> int:
        return len(self.first)

    def pixels(self) -> np.ndarray:
        """(H, W) bool: the pixels on either side of an edge (``first`` and ``second``)."""
        mask = np.zeros(self.shape[0] * self.shape[1], dtype=bool)
        mask[self.first] = mask[self.second] = True
        return mask.reshape(self.shape)


def edge_crossings(face: np.ndarray, *, valid: np.ndarray | None = None,
                   adjacent: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None) -> EdgeCrossings:
    """Every row and column quadruple of pixels straddling an edge between two faces.

    Parameters
    ----------
    face : (H, W) int array
        Face label per pixel, negative for none.
    valid : (H, W) bool array, optional
        Pixels that may take part (e.g. where test and reference show the same object); all four
        pixels of a quadruple must be valid.
    adjacent : callable, optional
        ``adjacent(face_a, face_b) -> bool array``: which differing faces meet at a polygon edge
        (:meth:`harness.analysis.polygons.PolygonMap.adjacent`); without it any two faces do.

    Raises
    ------
    ValueError
        If ``face`` is not 2-D or ``valid`` has another shape or is not boolean.
    """
    face = np.asarray(face)
    if face.ndim != 2:
        raise ValueError(f"face: must be an (H, W) array, got shape {face.shape}")
    if valid is None:
        valid = np.ones(face.shape, dtype=bool)
    valid = np.asarray(valid)
    if valid.shape != face.shape or valid.dtype != np.bool_:
        raise ValueError(f"valid: must be a boolean array of shape {face.shape}, "
                         f"got {valid.dtype} {valid.shape}")
    index = np.arange(face.size).reshape(face.shape)
    usable = valid & (face >= 0)
    parts = []
    for axis in (1, 0):
        # Work along rows; the column pass sees the transposed arrays.
        f, ok, idx = (face, usable, index) if axis == 1 else (face.T, usable.T, index.T)
        f0, f1, f2, f3 = f[:, :-3], f[:, 1:-2], f[:, 2:-1], f[:, 3:]
        quad = (f1 != f2) & (f0 == f1) & (f3 == f2) & ok[:, :-3] & ok[:, 1:-2] & ok[:, 2:-1] & ok[:, 3:]
        rows, cols = np.nonzero(quad)
        if adjacent is not None and len(rows):
            meet = np.asarray(adjacent(f1[rows, cols], f2[rows, cols]), dtype=bool)
            rows, cols = rows[meet], cols[meet]
        parts.append([idx[rows, cols + k] for k in range(4)] + [np.full(len(rows), axis)])
    before, first, second, after, axes = (np.concatenate([p[k] for p in parts]) for k in range(5))
    return EdgeCrossings(face.shape, before, first, second, after, axes)


def _flat_luminance(image: np.ndarray) -> np.ndarray:
    return luminance(image).ravel()


def gradient_jump(image: np.ndarray, crossings: EdgeCrossings) -> np.ndarray:
    """``g_out - g_in`` at each crossing (luminance per pixel; module text)."""
    i = _flat_luminance(image)
    return (i[crossings.after] - i[crossings.second]) - (i[crossings.first] - i[crossings.before])


def value_jump(image: np.ndarray, crossings: EdgeCrossings) -> np.ndarray:
    """``I(second) - I(first) - (g_in + g_out) / 2`` at each crossing (luminance; module text)."""
    i = _flat_luminance(image)
    g_in = i[crossings.first] - i[crossings.before]
    g_out = i[crossings.after] - i[crossings.second]
    return i[crossings.second] - i[crossings.first] - 0.5 * (g_in + g_out)


def lightness(image: np.ndarray) -> np.ndarray:
    """CIE 1976 L* (0-100) of the displayed image: luminance clipped to [0, 1], display white Y = 1.

    The clipping is what the PNG previews show (:func:`harness.imageio.write_png_preview`).
    """
    y = np.clip(luminance(image), 0.0, 1.0)
    delta = 6.0 / 29.0
    f = np.where(y > delta**3, np.cbrt(y), y / (3.0 * delta**2) + 4.0 / 29.0)
    return 116.0 * f - 16.0


def centre_surround(values: np.ndarray, viewing: Viewing) -> np.ndarray:
    """The balanced difference-of-Gaussians response (centre minus surround) of an (H, W) array.

    Borders replicate the nearest pixel.
    """
    values = np.asarray(values, dtype=np.float64)
    centre = ndimage.gaussian_filter(values, viewing.centre_sigma_px, mode="nearest", truncate=_TRUNCATE)
    surround = ndimage.gaussian_filter(values, viewing.surround_sigma_px, mode="nearest", truncate=_TRUNCATE)
    return centre - surround


def band_response(test: np.ndarray, reference: np.ndarray, valid: np.ndarray,
                  viewing: Viewing | None = None) -> np.ndarray:
    """(H, W) ΔL*: the centre-surround response to the lightness difference test - reference.

    The difference is taken on ``valid`` pixels (both images show the same object there) and extended
    beyond them by the nearest valid value, so that silhouettes that differ between the two renders and
    the cut at the object's outline add no step of their own.

    Raises
    ------
    ValueError
        If ``valid`` selects no pixel or does not match the images.
    """
    viewing = viewing or Viewing()
    difference = lightness(test) - lightness(reference)
    valid = np.asarray(valid)
    if valid.shape != difference.shape or valid.dtype != np.bool_:
        raise ValueError(f"valid: must be a boolean array of shape {difference.shape}, got {valid.dtype} "
                         f"{valid.shape}")
    if not valid.any():
        raise ValueError("valid: selects no pixel; test and reference show no object in common")
    nearest = ndimage.distance_transform_edt(~valid, return_distances=False, return_indices=True)
    return centre_surround(difference[tuple(nearest)], viewing)


def near_edges(crossings: EdgeCrossings, valid: np.ndarray, viewing: Viewing) -> np.ndarray:
    """(H, W) bool: valid pixels within two surround σ of a pixel beside an edge.

    There the centre-surround response to an isolated kink has fallen to 4 % of its peak (with the
    default radii).
    """
    edge = crossings.pixels()
    if not edge.any():
        return np.zeros(crossings.shape, dtype=bool)
    return valid & (ndimage.distance_transform_edt(~edge) <= 2.0 * viewing.surround_sigma_px)


def summarise(values: np.ndarray) -> dict:
    """count, mean, max and sum of ``|values|`` (mean and max None when there are none)."""
    magnitude = np.abs(np.asarray(values, dtype=np.float64))
    if magnitude.size == 0:
        return {"count": 0, "mean": None, "max": None, "sum": 0.0}
    return {"count": int(magnitude.size), "mean": float(magnitude.mean()), "max": float(magnitude.max()),
            "sum": float(magnitude.sum())}


def mach_measures(test: np.ndarray, reference: np.ndarray, crossings: EdgeCrossings, valid: np.ndarray,
                  viewing: Viewing | None = None) -> dict:
    """Physical and perceptual Mach-band numbers of ``test`` against ``reference``.

    Parameters
    ----------
    test, reference : (H, W, 3) linear RGB or (H, W) luminance
    crossings
        From :func:`edge_crossings` (with the same ``valid``).
    valid : (H, W) bool
        Pixels where both show the same object.
    viewing
        The observer of the perceptual measure.

    Returns
    -------
    dict
        ``gradient_jump``: summary (:func:`summarise`) of |test jump - reference jump| over the crossings
        (luminance per pixel); ``gradient_jump_test`` and ``gradient_jump_reference``: of each image's
        own |jump|; ``value_jump``: of |test value jump - reference value jump| (luminance);
        ``band``: summary of |band response| (ΔL*) over the :func:`near_edges` pixels (``count`` is
        their number, ``sum`` the integrated strength in ΔL*·pixels, ``max`` the strongest band).
    """
    viewing = viewing or Viewing()
    jump_test, jump_reference = gradient_jump(test, crossings), gradient_jump(reference, crossings)
    response = band_response(test, reference, valid, viewing)
    near = near_edges(crossings, valid, viewing)
    return {
        "gradient_jump": summarise(jump_test - jump_reference),
        "gradient_jump_test": summarise(jump_test),
        "gradient_jump_reference": summarise(jump_reference),
        "value_jump": summarise(value_jump(test, crossings) - value_jump(reference, crossings)),
        "band": summarise(response[near]),
    }


def _profile_row(crossings: EdgeCrossings) -> int | None:
    """The image row with the most crossings along it (ties: nearest the middle)."""
    along_rows = crossings.first[crossings.axis == 1] // crossings.shape[1]
    if along_rows.size == 0:
        return None
    counts = np.bincount(along_rows, minlength=crossings.shape[0])
    distance = np.abs(np.arange(crossings.shape[0]) - (crossings.shape[0] - 1) / 2)
    return int(np.lexsort((distance, -counts))[0])


def plot_profiles(path: Path, row: int, reference: np.ndarray, tests: Mapping[str, np.ndarray],
                  responses: Mapping[str, np.ndarray], crossings: EdgeCrossings, valid: np.ndarray) -> None:
    """Luminance and band response along image ``row``: reference and every shading on one axis each."""
    width = crossings.shape[1]
    columns = np.flatnonzero(valid[row])
    lo, hi = (int(columns.min()), int(columns.max()) + 1) if columns.size else (0, width)
    x = np.arange(lo, hi) + 0.5
    edges = crossings.second[(crossings.axis == 1) & (crossings.first // width == row)] % width
    fig = figure(figsize=(8.0, 6.0))
    top, bottom = fig.subplots(2, 1, sharex=True)
    top.plot(x, luminance(reference)[row, lo:hi], color="black", lw=2.0, label="reference (analytic)")
    for name, image in tests.items():
        top.plot(x, luminance(image)[row, lo:hi], lw=1.2, label=name)
        bottom.plot(x, responses[name][row, lo:hi], lw=1.2, label=name)
    for axis in (top, bottom):
        for edge in edges:
            axis.axvline(edge, color="grey", lw=0.6, ls=":")
    bottom.axhline(0.0, color="black", lw=0.8)
    top.set_ylabel("luminance (linear)")
    top.set_title(f"Profile along row {row} (dotted: polygon edges)")
    top.legend(fontsize=8)
    bottom.set_ylabel("band response ΔL* (DoG)")
    bottom.set_xlabel("x (pixels)")
    save_figure(fig, path)


def plot_band_maps(path: Path, responses: Mapping[str, np.ndarray], valid: np.ndarray) -> None:
    """The band response of every shading, one panel each, on one symmetric colour scale."""
    limit = max((float(np.abs(r[valid]).max()) for r in responses.values()), default=1.0) or 1.0
    fig = figure(figsize=(4.0 * len(responses), 3.6))
    axes = np.atleast_1d(fig.subplots(1, len(responses)))
    for axis, (name, response) in zip(axes, responses.items(), strict=True):
        shown = axis.imshow(np.where(valid, response, np.nan), cmap="RdBu_r", vmin=-limit, vmax=limit)
        axis.set_title(f"{name}: band response")
        axis.set_axis_off()
    fig.colorbar(shown, ax=list(axes), label="ΔL*", shrink=0.8)
    save_figure(fig, path)


def analyse_mach_bands(reference, renders: Mapping[str, object], polygons: PolygonMap, out_dir: Path,
                       viewing: Viewing | None = None) -> dict:
    """Mach-band numbers of every shading against ``reference``, written with figures to ``out_dir``.

    Parameters
    ----------
    reference
        The analytic Mitsuba render (``.rgb``, ``.aovs["object_id"]``).
    renders
        Shading name -> raster render of the same view, at the polygon map's tessellation.
    polygons
        :func:`harness.analysis.polygons.polygon_map` of the rasterized triangles.
    out_dir
        Receives ``mach.json``, ``mach_profiles.png`` and ``mach_band_maps.png``.

    Returns
    -------
    dict
        ``viewing``, ``crossings`` (their number), ``profile_row`` and, per shading, :func:`mach_measures`.
    """
    viewing = viewing or Viewing()
    object_ids = [reference.aovs["object_id"], *(r.aovs["object_id"] for r in renders.values())]
    valid = polygons.agrees_with(*object_ids)
    crossings = edge_crossings(polygons.face, valid=valid, adjacent=polygons.adjacent)
    result = {"viewing": viewing.to_dict(), "crossings": len(crossings), "profile_row": None, "shadings": {},
              "figures": []}
    if not valid.any():
        result["reason"] = "the renders and the reference show no object at the same pixels"
        write_json(out_dir / "mach.json", result, sort_keys=False)
        return result
    responses = {}
    for name, render in renders.items():
        result["shadings"][name] = mach_measures(render.rgb, reference.rgb, crossings, valid, viewing)
        responses[name] = band_response(render.rgb, reference.rgb, valid, viewing)
    row = _profile_row(crossings)
    result["profile_row"] = row
    if row is not None and renders:
        plot_profiles(out_dir / "mach_profiles.png", row, reference.rgb,
                      {name: r.rgb for name, r in renders.items()}, responses, crossings, valid)
        plot_band_maps(out_dir / "mach_band_maps.png", responses, valid)
        result["figures"] = ["mach_profiles.png", "mach_band_maps.png"]
    write_json(out_dir / "mach.json", result, sort_keys=False)
    return result
