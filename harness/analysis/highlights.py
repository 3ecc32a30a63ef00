"""Specular highlights: how Gouraud shading misses or smears them at low polygon counts, and Phong does not.

Every number compares the luminance ``S`` of a test's ``specular`` AOV with that of the analytic Mitsuba
reference ``S_ref`` (the seed's ks·cosⁿα term alone, so diffuse light does not blur the comparison):

- ``peak_ratio`` = max S / max S_ref; ``loss`` = 1 - peak_ratio (1: highlight missed, 0: its peak kept;
  negative: brighter than the truth).
- ``area_ratio``: pixels with S >= ½ max S_ref over the reference's own count of such pixels (its area at
  half maximum): 0 when the highlight is missed, above 1 when it is smeared at full strength.
- ``spread_ratio``: pixels with S >= ½ max S (the test's own half maximum) over the reference's: the shape
  of whatever highlight the test has, however dim; Gouraud's coarse highlights spread over whole
  triangles.
- ``centroid_shift_px``: distance in pixels between the S-weighted centroids of the two half-maximum
  regions (pixel centres at (i + ½, j + ½)); None when the test has no specular light at all. With several
  highlights in view it is the shift of their common centroid.
- ``energy_ratio`` = ΣS / ΣS_ref: the specular light the image carries in all.

Where Gouraud's highlight lands depends on how close a vertex happens to lie to the mirror direction, so
one orientation of the mesh gives numbers that jump up and down with tessellation. For spheres the
reference does not change when the sphere is rotated about its centre, so :func:`highlight_sweep` also
reports each number averaged over ``orientations`` rotations that place the ideal highlight normal on a
Fibonacci lattice of directions spread evenly over the mesh: the expected value over where the highlight
falls relative to the vertices.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path

import numpy as np

from harness.figures import figure, save_figure
from harness.jsonio import write_json
from harness.metrics._core import luminance
from harness.scene import model as m
from harness.scene.geometry import TriangleMesh
from harness.vocabulary import INTERPOLATED_SHADINGS

#: The sweep of the project's issue: tessellations (segments around a sphere) and Phong exponents n.
TESSELLATIONS = (4, 6, 8, 12, 16, 24, 32, 48, 64)
EXPONENTS = (10.0, 30.0, 100.0, 300.0)
#: Orientations averaged per sphere; 16 keep the standard error of the mean loss below about 0.05
#: (measured on the specular sphere).
ORIENTATIONS = 16
_MEASURES = ("peak_ratio", "loss", "area_ratio", "spread_ratio", "centroid_shift_px", "energy_ratio")


def _specular_luminance(specular: np.ndarray, name: str) -> np.ndarray:
    s = luminance(specular)
    if not np.isfinite(s).all():
        raise ValueError(f"{name}: has NaN or infinite values")
    return s


def _centroid(s: np.ndarray, region: np.ndarray) -> np.ndarray:
    rows, cols = np.nonzero(region)
    weight = s[rows, cols]
    return np.array([np.sum(weight * (cols + 0.5)), np.sum(weight * (rows + 0.5))]) / weight.sum()


def highlight_measures(test_specular: np.ndarray, reference_specular: np.ndarray) -> dict:
    """The module's numbers for one test image against the reference.

    Parameters
    ----------
    test_specular, reference_specular : (H, W, 3) or (H, W)
        The ``specular`` AOVs (linear RGB, or their luminance).

    Returns
    -------
    dict
        The module's measures plus ``peak``, ``area_px`` and ``spread_px`` of test and reference.

    Raises
    ------
    ValueError
        If the shapes differ, a value is not finite, or the reference has no specular light.
    """
    s = _specular_luminance(test_specular, "test_specular")
    s_ref = _specular_luminance(reference_specular, "reference_specular")
    if s.shape != s_ref.shape:
        raise ValueError(f"test_specular is {s.shape} pixels but reference_specular is {s_ref.shape}")
    peak_ref = float(s_ref.max())
    if not peak_ref > 0:
        raise ValueError("reference_specular: has no specular light, so there is no highlight to compare")
    peak = float(s.max())
    level = 0.5 * peak_ref
    area_ref = int(np.count_nonzero(s_ref >= level))
    area = int(np.count_nonzero(s >= level))
    own_ref = s_ref >= level
    shift = None
    spread = 0
    if peak > 0:
        own = s >= 0.5 * peak
        spread = int(np.count_nonzero(own))
        shift = float(np.linalg.norm(_centroid(s, own) - _centroid(s_ref, own_ref)))
    return {
        "peak_ratio": peak / peak_ref, "loss": 1.0 - peak / peak_ref,
        "area_ratio": area / area_ref, "spread_ratio": spread / area_ref, "centroid_shift_px": shift,
        "energy_ratio": float(s.sum() / s_ref.sum()),
        "peak": peak, "reference_peak": peak_ref, "area_px": area, "reference_area_px": area_ref,
        "spread_px": spread,
    }


def is_specular(material: m.Material) -> bool:
    return max(material.ks) > 0


def with_exponent(scene: m.Scene, n: float) -> m.Scene:
    """``scene`` with the Phong exponent of every specular material set to ``n``."""
    if not (math.isfinite(n) and n >= 0):
        raise ValueError(f"n: must be a finite exponent >= 0, got {n!r}")
    materials = {name: dataclasses.replace(mat, n=float(n)) if is_specular(mat) else mat
                 for name, mat in scene.materials.items()}
    return dataclasses.replace(scene, materials=materials)


def fibonacci_directions(count: int) -> np.ndarray:
    """(count, 3) unit vectors spread evenly over the sphere (the Fibonacci lattice, equal-area rows)."""
    if count < 1:
        raise ValueError(f"count: must be >= 1, got {count}")
    k = np.arange(count) + 0.5
    z = 1.0 - 2.0 * k / count
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (1.0 + math.sqrt(5.0)) * k
    return np.stack([r * np.cos(phi), z, r * np.sin(phi)], axis=1)


def rotation_onto(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """The 3×3 rotation of least angle taking unit vector ``a`` to unit vector ``b`` (Rodrigues)."""
    a, b = np.asarray(a, dtype=np.float64), np.asarray(b, dtype=np.float64)
    axis = np.cross(a, b)
    sin, cos = float(np.linalg.norm(axis)), float(a @ b)
    if sin < 1e-12:
        if cos > 0:
            return np.eye(3)
        # Opposite vectors: half a turn about any axis perpendicular to a.
        other = np.array([1.0, 0.0, 0.0]) if abs(a[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
        axis = np.cross(a, other)
        sin, cos = 0.0, -1.0
        axis /= np.linalg.norm(axis)
    else:
        axis /= sin
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    return np.eye(3) + sin * k + (1.0 - cos) * (k @ k)


def highlight_normal(scene: m.Scene, obj: m.Sphere, reference) -> np.ndarray:
    """Unit outward normal of ``obj`` where the reference's specular peaks on it (towards the camera if
    it shows none)."""
    s = luminance(reference.aovs["specular"])
    on_object = np.rint(reference.aovs["object_id"]) == obj.index + 1
    centre = np.asarray(obj.center, dtype=np.float64)
    if on_object.any() and s[on_object].max() > 0:
        j, i = np.unravel_index(np.argmax(np.where(on_object, s, -1.0)), s.shape)
        direction = reference.aovs["position"][j, i].astype(np.float64) - centre
    else:
        direction = np.asarray(scene.camera.origin, dtype=np.float64) - centre
    return direction / np.linalg.norm(direction)


def rotated(mesh: TriangleMesh, rotation: np.ndarray, centre: np.ndarray) -> TriangleMesh:
    """``mesh`` rotated about ``centre``."""
    return TriangleMesh((mesh.p_world - centre) @ rotation.T + centre, mesh.faces, mesh.n_world @ rotation.T)


def _mean_measures(rows: Sequence[dict]) -> dict:
    out = {}
    for key in _MEASURES:
        values = [row[key] for row in rows if row[key] is not None]
        out[key] = float(np.mean(values)) if values else None
    losses = np.array([row["loss"] for row in rows])
    out["loss_std"] = float(losses.std())
    out["loss_sem"] = float(losses.std() / math.sqrt(len(losses)))
    return out


def highlight_sweep(scene: m.Scene, *, shadings: Sequence[str] = INTERPOLATED_SHADINGS,
                    tessellations: Sequence[int] = TESSELLATIONS, exponents: Sequence[float] = EXPONENTS,
                    orientations: int = ORIENTATIONS, progress: Callable[[str], None] | None = None) -> dict:
    """Highlight numbers over tessellation × exponent for each shading, against the analytic reference.

    Parameters
    ----------
    scene
        A scene with at least one specular material; its analytic shapes are the ground truth.
    shadings
        Raster shadings to sweep.
    tessellations, exponents
        The grid: every object's tessellation and every specular material's n.
    orientations
        Rotations averaged per sphere (module text); 1 keeps only the scene's own orientation.
    progress
        Called with a short message per (exponent, shading).

    Returns
    -------
    dict
        ``tessellations``, ``exponents``, ``orientations`` and ``results[shading][str(n)]``: a list, one
        entry per tessellation, of ``{"tessellation", "single": measures of the scene as given,
        "averaged": mean measures over the orientations (and ``loss_std``, ``loss_sem``)}``.

    Raises
    ------
    ValueError
        For no specular material, a non-analytic specular object, or an empty or invalid grid.
    """
    from harness.mitsuba.render import render_scene
    from harness.raster import render

    if not any(is_specular(scene.material_of(obj)) for obj in scene.objects):
        raise ValueError("scene: has no specular material (ks > 0), so it has no highlight to sweep")
    inexact = [obj.name for obj in scene.objects if is_specular(scene.material_of(obj)) and not obj.analytic]
    if inexact:
        raise ValueError(f"scene: specular objects {inexact} have no analytic reference to sweep against")
    if not tessellations or min(tessellations) < 1:
        raise ValueError(f"tessellations: need one or more integers >= 1, got {list(tessellations)}")
    if not exponents:
        raise ValueError("exponents: need at least one exponent")
    if orientations < 1:
        raise ValueError(f"orientations: must be >= 1, got {orientations}")
    spheres = [obj for obj in scene.objects if isinstance(obj, m.Sphere)]
    base_reference = render_scene(scene, geometry="analytic")
    rotations = {}
    for obj in spheres:
        normal = highlight_normal(scene, obj, base_reference)
        rotations[obj.index] = [rotation_onto(d, normal) for d in fibonacci_directions(orientations)]
    results: dict = {shading: {} for shading in shadings}
    for n in exponents:
        variant = with_exponent(scene, n)
        reference_specular = render_scene(variant, geometry="analytic").aovs["specular"]
        if not np.any(reference_specular > 0):
            from harness.errors import ParameterError

            raise ParameterError("exponents", f"{n:g}: the highlight underflows to 0 at every pixel of the reference, "
                                 "so there is none to measure; use a smaller exponent")
        for shading in shadings:
            if progress:
                progress(f"highlights: n = {n:g}, {shading}")
            rows = []
            for tessellation in tessellations:
                single = highlight_measures(render(variant, shading=shading, tessellation=tessellation)
                                            .aovs["specular"], reference_specular)
                entry = {"tessellation": int(tessellation), "single": single}
                if spheres and orientations > 1:
                    base = [obj.triangulate(tessellation) for obj in scene.objects]
                    per_orientation = []
                    for k in range(orientations):
                        meshes = [rotated(mesh, rotations[obj.index][k], np.asarray(obj.center))
                                  if obj.index in rotations else mesh
                                  for obj, mesh in zip(scene.objects, base, strict=True)]
                        specular = render(variant, shading=shading, meshes=meshes).aovs["specular"]
                        per_orientation.append(highlight_measures(specular, reference_specular))
                    entry["averaged"] = _mean_measures(per_orientation)
                rows.append(entry)
            results[shading][f"{n:g}"] = rows
    return {"tessellations": [int(t) for t in tessellations], "exponents": [float(n) for n in exponents],
            "orientations": orientations if spheres else 1, "results": results}


def plot_sweep(path: Path, sweep: Mapping) -> None:
    """Loss, area ratio, spread ratio and centroid shift against tessellation, one colour per exponent.

    Solid: Gouraud, dashed: Phong (other shadings dotted); lines are orientation averages where the
    sweep has them, with the single orientation as markers.
    """
    styles = {"gouraud": "-", "phong": "--"}
    panels = (("loss", "highlight loss 1 − peak ratio"), ("area_ratio", "area ratio (≥ ½ reference peak)"),
              ("spread_ratio", "spread ratio (≥ ½ own peak)"), ("centroid_shift_px", "centroid shift (px)"))
    colours = {f"{n:g}": f"C{k}" for k, n in enumerate(sweep["exponents"])}
    fig = figure(figsize=(10.0, 7.5))
    axes = fig.subplots(2, 2).ravel()
    for axis, (key, label) in zip(axes, panels, strict=True):
        for shading, by_n in sweep["results"].items():
            for n, rows in by_n.items():
                t = [row["tessellation"] for row in rows]
                single = [row["single"][key] for row in rows]
                single = [np.nan if v is None else v for v in single]
                line = "averaged" in rows[0]
                values = [row["averaged"][key] for row in rows] if line else single
                values = [np.nan if v is None else v for v in values]
                axis.plot(t, values, styles.get(shading, ":"), color=colours[n], lw=1.4,
                          label=f"{shading}, n = {n}")
                if line:
                    axis.plot(t, single, "o", color=colours[n], ms=3, alpha=0.5)
        axis.set_xscale("log", base=2)
        axis.set_xticks(sweep["tessellations"], [str(t) for t in sweep["tessellations"]])
        axis.set_xlabel("tessellation (segments around)")
        axis.set_ylabel(label)
        axis.grid(alpha=0.3)
    axes[0].axhline(0.0, color="black", lw=0.8)
    axes[0].legend(fontsize=7, ncol=2)
    if sweep["orientations"] > 1:
        fig.suptitle(f"lines: mean over {sweep['orientations']} orientations; dots: the scene as given")
    save_figure(fig, path)


def _window(s_ref: np.ndarray) -> tuple[slice, slice]:
    """A square crop centred on the reference's highlight, a quarter of the image height across at least
    and four times its half-maximum extent, within the image."""
    rows, cols = np.nonzero(s_ref >= 0.5 * s_ref.max())
    height, width = s_ref.shape
    half = min(max(height // 8, 2 * int(max(np.ptp(rows), np.ptp(cols))) + 2), height // 2, width // 2)
    centre_row, centre_col = int(rows.mean()), int(cols.mean())
    top = min(max(centre_row - half, 0), height - 2 * half)
    left = min(max(centre_col - half, 0), width - 2 * half)
    return slice(top, top + 2 * half), slice(left, left + 2 * half)


def plot_images(path: Path, scene: m.Scene, reference_specular: np.ndarray, shadings: Sequence[str],
                tessellations: Sequence[int]) -> None:
    """The specular AOV of the reference and of each shading at a few tessellations (one scale)."""
    from harness.raster import render

    s_ref = luminance(reference_specular)
    limit = float(s_ref.max()) or 1.0
    window = _window(s_ref)
    fig = figure(figsize=(2.2 * (len(tessellations) + 1), 2.2 * len(shadings)))
    axes = np.atleast_2d(fig.subplots(len(shadings), len(tessellations) + 1))
    for row, shading in enumerate(shadings):
        axes[row, 0].imshow(s_ref[window], cmap="magma", vmin=0, vmax=limit)
        axes[row, 0].set_title("reference", fontsize=8)
        for col, tessellation in enumerate(tessellations, start=1):
            s = luminance(render(scene, shading=shading, tessellation=tessellation).aovs["specular"])
            axes[row, col].imshow(s[window], cmap="magma", vmin=0, vmax=limit)
            axes[row, col].set_title(f"{shading}, tess {tessellation}", fontsize=8)
    for axis in axes.ravel():
        axis.set_axis_off()
    save_figure(fig, path)


def analyse_highlights(scene: m.Scene, reference, renders: Mapping[str, object], out_dir: Path, *,
                       tessellations: Sequence[int] = TESSELLATIONS, exponents: Sequence[float] = EXPONENTS,
                       orientations: int = ORIENTATIONS,
                       progress: Callable[[str], None] | None = None) -> dict:
    """Highlight numbers of the scene as given and, where it allows, the tessellation × n sweep.

    Parameters
    ----------
    scene, reference
        The scene and its analytic Mitsuba render.
    renders
        Shading name -> raster render of the scene as given.
    out_dir
        Receives ``highlights.json`` and, with a sweep, ``highlights_sweep.png`` and
        ``highlights_images.png``.

    Returns
    -------
    dict
        ``applicable`` (False, with ``reason``, for scenes without a highlight), ``scene``: measures per
        shading, ``sweep``: :func:`highlight_sweep` (None, with ``sweep_reason``, where a specular object
        has no analytic form), ``figures``.
    """
    result: dict = {"applicable": False, "figures": []}
    specular_objects = [obj for obj in scene.objects if is_specular(scene.material_of(obj))]
    if not specular_objects or not luminance(reference.aovs["specular"]).max() > 0:
        result["reason"] = "no specular light in the reference"
        write_json(out_dir / "highlights.json", result, sort_keys=False)
        return result
    result["applicable"] = True
    result["scene"] = {name: highlight_measures(r.aovs["specular"], reference.aovs["specular"])
                       for name, r in renders.items()}
    swept = [s for s in renders if s != "flat"]
    inexact = [obj.name for obj in specular_objects if not obj.analytic]
    result["sweep"] = None
    if inexact:
        result["sweep_reason"] = f"specular objects {inexact} have no analytic reference"
    elif swept:
        sweep = highlight_sweep(scene, shadings=swept, tessellations=tessellations, exponents=exponents,
                                orientations=orientations, progress=progress)
        result["sweep"] = sweep
        plot_sweep(out_dir / "highlights_sweep.png", sweep)
        shown = [t for t in tessellations if t in (4, 8, 16, 32, 64)] or list(tessellations)
        plot_images(out_dir / "highlights_images.png", scene, reference.aovs["specular"], swept, shown)
        result["figures"] = ["highlights_sweep.png", "highlights_images.png"]
    write_json(out_dir / "highlights.json", result, sort_keys=False)
    return result
