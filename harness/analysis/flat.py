"""Flat shading: one intensity per polygon, and when the seed's "valid assumptions" make it exact.

Per triangle ``t`` of the rasterized mesh with ``n_t`` pixels (those where the flat render, the reference
and :func:`harness.analysis.polygons.polygon_map` agree on the object), in luminance ``I``:

- ``error_t`` = mean of the flat render over the pixels - mean of the reference over them: how wrong the
  triangle's one value is;
- ``variation_t`` = standard deviation of the reference over the pixels: the change inside the polygon
  that no single value can follow.

Because flat shading is constant on a triangle, the mean squared pixel error splits exactly into the two:
``mean((flat - ref)²) = Σ n_t (error_t² + variation_t²) / Σ n_t`` (:func:`summarise_polygon_errors`
reports the square roots ``rms_error``, ``rms_variation`` and ``pixel_rms``).

The seed says flat shading is exact when (1) the object is a polyhedron, not an approximation of a curved
surface; (2) the lights are far enough for N·L and the attenuation to be constant over a polygon; (3) the
viewer is far enough for V·R to be constant. :func:`assumption_study` renders a faceted sphere (a true
polyhedron, with the Mitsuba reference on the same facets) where all three hold, then breaks one at a
time: a point light of equal irradiance moving closer, a specular surface seen from closer (at the same
framing), and the facets compared with the curved sphere they approximate.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from harness.analysis.polygons import PolygonMap, polygon_map
from harness.figures import figure, save_figure
from harness.jsonio import write_json
from harness.metrics._core import luminance
from harness.scene import loads
from harness.scene import model as m

#: Distances (in sphere radii) of the study's point light and viewer, and the facet counts of its curved
#: case; "far" is the distance where an assumption is taken to hold.
LIGHT_DISTANCES = (100.0, 30.0, 10.0, 5.0, 3.0, 2.0)
VIEWER_DISTANCES = (100.0, 30.0, 10.0, 5.0, 3.0, 2.0)
CURVED_TESSELLATIONS = (6, 8, 12, 24, 48)
FAR = 100.0
#: The study's polyhedron: a faceted UV sphere of this many segments around.
POLYHEDRON_TESSELLATION = 8
#: Half the width the study's camera frames at any distance (in sphere radii), so facets keep their size.
_FRAME_HALF_WIDTH = 1.3
#: Unit direction from the sphere's centre to the study's light (upper left front).
_TO_LIGHT = np.array([-1.0, 1.0, 1.0]) / math.sqrt(3.0)


@dataclass(frozen=True)
class PolygonErrors:
    """Per-triangle numbers (module text): arrays over the triangles that cover at least one pixel.

    ``flat_value`` and ``reference_mean`` are the two means over the triangle's pixels, ``error`` their
    difference, ``variation`` the reference's standard deviation there and ``flat_spread`` the range
    (max - min) of the flat render there (0 when it really is one value per triangle).
    """

    face: np.ndarray
    pixels: np.ndarray
    flat_value: np.ndarray
    reference_mean: np.ndarray
    error: np.ndarray
    variation: np.ndarray
    flat_spread: np.ndarray

    def error_map(self, face_map: np.ndarray, values: np.ndarray | None = None) -> np.ndarray:
        """(H, W): each pixel of a measured triangle gets that triangle's ``values`` (default its error),
        NaN elsewhere."""
        values = self.error if values is None else values
        lookup = np.full(max(int(face_map.max()) + 1, int(self.face.max(initial=-1)) + 1, 1), np.nan)
        lookup[self.face] = values
        return np.where(face_map >= 0, lookup[np.maximum(face_map, 0)], np.nan)


def polygon_errors(flat: np.ndarray, reference: np.ndarray, face: np.ndarray,
                   valid: np.ndarray) -> PolygonErrors:
    """Per-triangle error and variation of a flat render against a reference.

    Parameters
    ----------
    flat, reference : (H, W, 3) linear RGB or (H, W) luminance
    face : (H, W) int
        Triangle per pixel, negative for none.
    valid : (H, W) bool
        Pixels to use (where both images show the triangle's object).

    Raises
    ------
    ValueError
        If the shapes differ, or no valid pixel shows a triangle.
    """
    test, ref = luminance(flat), luminance(reference)
    face = np.asarray(face)
    if not (test.shape == ref.shape == face.shape == np.shape(valid)):
        raise ValueError(f"flat {test.shape}, reference {ref.shape}, face {face.shape} and valid "
                         f"{np.shape(valid)} must have one (H, W) shape")
    use = np.asarray(valid, dtype=bool) & (face >= 0)
    if not use.any():
        raise ValueError("valid: selects no pixel that shows a triangle")
    ids, label = np.unique(face[use], return_inverse=True)
    count = np.bincount(label).astype(np.float64)

    def mean(values):
        return np.bincount(label, weights=values) / count

    t, r = test[use], ref[use]
    flat_value, reference_mean = mean(t), mean(r)
    variation = np.sqrt(np.maximum(mean(r * r) - reference_mean**2, 0.0))
    highest, lowest = np.full(len(ids), -np.inf), np.full(len(ids), np.inf)
    np.maximum.at(highest, label, t)
    np.minimum.at(lowest, label, t)
    return PolygonErrors(ids, count.astype(np.int64), flat_value, reference_mean, flat_value - reference_mean,
                         variation, highest - lowest)


def summarise_polygon_errors(errors: PolygonErrors) -> dict:
    """Pixel-weighted summary of :class:`PolygonErrors` (luminance units unless said otherwise).

    ``polygons``, ``pixels``; ``mean_abs_error`` = Σ n|error| / Σ n; ``max_abs_error``;
    ``relative_mean_abs_error`` = Σ n|error| / Σ n·reference_mean (dimensionless); ``rms_error``,
    ``rms_variation`` and their root-sum-square ``pixel_rms`` (module text); ``max_flat_spread``: the
    largest range (max - min) of the flat render inside one triangle (0 for a truly flat render).
    """
    n = errors.pixels.astype(np.float64)
    total = n.sum()
    rms_error = math.sqrt(float(np.sum(n * errors.error**2) / total))
    rms_variation = math.sqrt(float(np.sum(n * errors.variation**2) / total))
    reference_sum = float(np.sum(n * errors.reference_mean))
    abs_sum = float(np.sum(n * np.abs(errors.error)))
    return {
        "polygons": len(errors.face), "pixels": int(total),
        "mean_abs_error": abs_sum / total,
        "max_abs_error": float(np.abs(errors.error).max()),
        "relative_mean_abs_error": abs_sum / reference_sum if reference_sum > 0 else None,
        "rms_error": rms_error, "rms_variation": rms_variation,
        "pixel_rms": math.hypot(rms_error, rms_variation),
        "max_flat_spread": float(errors.flat_spread.max()),
    }


def measure_flat(scene: m.Scene, flat_render, reference,
                 polygons: PolygonMap | None = None) -> tuple[dict, PolygonErrors]:
    """Summary and per-triangle errors of ``flat_render`` against ``reference`` (renders of ``scene``)."""
    polygons = polygons or polygon_map(scene)
    valid = polygons.agrees_with(flat_render.aovs["object_id"], reference.aovs["object_id"])
    errors = polygon_errors(flat_render.rgb, reference.rgb, polygons.face, valid)
    return summarise_polygon_errors(errors), errors


def assumption_scene(*, light_distance: float | None = None, viewer_distance: float = FAR,
                     specular: bool = False, tessellation: int = POLYHEDRON_TESSELLATION, width: int = 96,
                     height: int = 72) -> m.Scene:
    """The study's scene: a faceted unit sphere at the origin, lit from the upper left front.

    Parameters
    ----------
    light_distance
        None: a directional light of irradiance 1. Else a point light that far from the centre, with
        intensity d² and inverse-square attenuation, so that the irradiance at the centre is 1 too.
    viewer_distance
        Camera distance from the centre along +z; the field of view keeps the framing fixed.
    specular
        ks = 0.5, n = 20 instead of a purely diffuse surface.
    tessellation, width, height
        Facets of the sphere and image size.

    Raises
    ------
    ValueError
        If a distance is not above 1.5 radii (the camera's near plane must stay outside the sphere).
    """
    for name, value in (("light_distance", light_distance), ("viewer_distance", viewer_distance)):
        if value is not None and not (math.isfinite(value) and value > 1.5):
            raise ValueError(f"{name}: must be a distance > 1.5 sphere radii, got {value!r}")
    fov = math.degrees(2.0 * math.atan(_FRAME_HALF_WIDTH / viewer_distance))
    if light_distance is None:
        direction = ", ".join(f"{-c:.17g}" for c in _TO_LIGHT)
        light = f'type = "directional"\ndirection = [{direction}]\nintensity = 1.0'
    else:
        position = ", ".join(f"{light_distance * c:.17g}" for c in _TO_LIGHT)
        light = (f'type = "point"\nposition = [{position}]\nintensity = {light_distance**2:.17g}\n'
                 f"attenuation = [0.0, 0.0, 1.0]")
    material = "ks = 0.5\nn = 20.0" if specular else "ks = 0.0"
    return loads(f"""
[camera]
origin = [0.0, 0.0, {viewer_distance:.17g}]
target = [0.0, 0.0, 0.0]
fov = {fov:.17g}
width = {width}
height = {height}
near = {viewer_distance - 1.5:.17g}
far = {viewer_distance + 1.5:.17g}
[ambient]
intensity = 0.1
[materials.facets]
ka = 1.0
kd = 0.7
{material}
[[objects]]
shape = "sphere"
material = "facets"
radius = 1.0
smooth = false
tessellation = {tessellation}
[[lights]]
{light}
""")


def _flat_error(scene: m.Scene, geometry: str) -> dict:
    from harness.mitsuba.render import render_scene
    from harness.raster import render

    summary, _ = measure_flat(scene, render(scene, shading="flat"), render_scene(scene, geometry=geometry))
    return summary


def assumption_study(*, light_distances: Sequence[float] = LIGHT_DISTANCES,
                     viewer_distances: Sequence[float] = VIEWER_DISTANCES,
                     curved_tessellations: Sequence[int] = CURVED_TESSELLATIONS, width: int = 96,
                     height: int = 72, progress: Callable[[str], None] | None = None) -> dict:
    """Flat shading's per-polygon error where the seed's assumptions hold, and as each one fails.

    Returns
    -------
    dict
        ``valid``: :func:`summarise_polygon_errors` of the polyhedron under a directional light, diffuse,
        seen from ``FAR``, against the Mitsuba render of the same facets; ``light``: a list of
        ``{"distance", **summary}`` for a point light at each distance; ``viewer``: the specular
        polyhedron under the directional light seen from each distance; ``curved``: the diffuse facets
        of each tessellation against the analytic sphere, under the directional light, from ``FAR``.
    """
    size = {"width": width, "height": height}
    if progress:
        progress("flat: assumption study")
    result = {"far": FAR, "polyhedron_tessellation": POLYHEDRON_TESSELLATION,
              "valid": _flat_error(assumption_scene(**size), "mesh")}
    result["light"] = [{"distance": d, **_flat_error(assumption_scene(light_distance=d, **size), "mesh")}
                       for d in light_distances]
    result["viewer"] = [
        {"distance": d, **_flat_error(assumption_scene(viewer_distance=d, specular=True, **size), "mesh")}
        for d in viewer_distances]
    result["curved"] = [
        {"tessellation": t, **_flat_error(assumption_scene(tessellation=t, **size), "analytic")}
        for t in curved_tessellations]
    return result


def plot_assumptions(path: Path, study: dict) -> None:
    """Mean |per-polygon error| as the light comes closer, the viewer comes closer, and against the curve."""
    fig = figure(figsize=(12.0, 3.8))
    axes = fig.subplots(1, 3)
    valid = study["valid"]["mean_abs_error"]
    panels = (
        (axes[0], study["light"], "distance", "point light distance (radii)", "diffuse, viewer far"),
        (axes[1], study["viewer"], "distance", "viewer distance (radii)", "specular, light at infinity"),
        (axes[2], study["curved"], "tessellation", "facets around (tessellation)", "vs. the curved sphere"))
    for axis, rows, key, label, title in panels:
        x = [row[key] for row in rows]
        axis.loglog(x, [max(row["mean_abs_error"], 1e-12) for row in rows], "o-", label="mean |error|")
        axis.loglog(x, [max(row["rms_variation"], 1e-12) for row in rows], "s--",
                    label="rms within-polygon variation")
        axis.axhline(max(valid, 1e-12), color="black", lw=0.8, ls=":", label="all assumptions hold")
        axis.set_xticks(x, [f"{v:g}" for v in x])
        axis.minorticks_off()
        axis.set_xlabel(label)
        axis.set_title(title, fontsize=10)
        axis.grid(alpha=0.3, which="both")
    axes[0].set_ylabel("luminance")
    axes[0].legend(fontsize=8)
    save_figure(fig, path)


def plot_error_maps(path: Path, errors: PolygonErrors, face: np.ndarray) -> None:
    """Each triangle's error and its within-polygon variation, painted over its pixels."""
    error, variation = errors.error_map(face), errors.error_map(face, errors.variation)
    limit = float(np.nanmax(np.abs(error))) or 1.0
    fig = figure(figsize=(9.0, 3.6))
    left, right = fig.subplots(1, 2)
    shown = left.imshow(error, cmap="RdBu_r", vmin=-limit, vmax=limit)
    fig.colorbar(shown, ax=left, label="flat − reference mean (luminance)", shrink=0.8)
    left.set_title("per-polygon error")
    shown = right.imshow(variation, cmap="viridis", vmin=0)
    fig.colorbar(shown, ax=right, label="reference std (luminance)", shrink=0.8)
    right.set_title("within-polygon variation")
    for axis in (left, right):
        axis.set_axis_off()
    save_figure(fig, path)


def analyse_flat(scene: m.Scene, flat_render, reference, reference_mesh, polygons: PolygonMap,
                 out_dir: Path, *, study: bool = True, progress: Callable[[str], None] | None = None) -> dict:
    """Flat shading's per-polygon error on ``scene`` and, with ``study``, the assumption study.

    Parameters
    ----------
    flat_render
        The raster render with ``shading="flat"``.
    reference, reference_mesh
        Mitsuba renders with ``geometry="analytic"`` (the truth) and ``"mesh"`` (the same triangles, so
        the surface error of the facets drops out and what remains is the light and viewer assumptions).
    out_dir
        Receives ``flat.json``, ``flat_errors.png`` and, with ``study``, ``flat_assumptions.png``.
    """
    analytic, errors = measure_flat(scene, flat_render, reference, polygons)
    mesh, _ = measure_flat(scene, flat_render, reference_mesh, polygons)
    result = {"against_analytic": analytic, "against_mesh": mesh, "figures": ["flat_errors.png"]}
    plot_error_maps(out_dir / "flat_errors.png", errors, polygons.face)
    if study:
        result["assumptions"] = assumption_study(progress=progress)
        plot_assumptions(out_dir / "flat_assumptions.png", result["assumptions"])
        result["figures"].append("flat_assumptions.png")
    write_json(out_dir / "flat.json", result, sort_keys=False)
    return result
