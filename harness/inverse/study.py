"""How well do normals and material come back from images, and where does it break?

:func:`accuracy_study` renders a sphere with Mitsuba (``render_scene``, analytic geometry, pixel-centre
samples) under rings of directional lights, runs :func:`~harness.inverse.photometric.photometric_stereo`
and compares with the render's ``normal`` AOV. Factors, one at a time around a baseline (6 lights 35° off
the view axis, ``kd = 0.7``, ``ks = 0``, no noise, no ambient):

- image noise σ (Gaussian, added to every channel, fixed seeds; ``noise_sigma`` = σ is given to the solver);
- the number of lights K (at σ = 0.01);
- the specular coefficient ks (n = 20) and the exponent n (ks = 0.3), each with the robust solver and with
  plain least squares (``max_rejections = 0``);
- stability: grazing lights (slant 60°-85°), nearly coplanar lights (three lights tilted ε out of one
  plane), cast shadows (a sphere over a floor, floor pixels), a known vs an estimated ambient term.

Errors are taken over the *recoverable* pixels (covered, and at least 3 lights in front per the true
normal) that the solver marks valid; ``valid_fraction`` is that count over the recoverable pixels. Rows
for flagged pixels report their error too (``flagged_p95``), to show what the flag protects from.

The material fit (:func:`~harness.inverse.fit.fit_by_rendering`) recovers kd, ks, n of the sphere from a
wrong start with Levenberg-Marquardt (with and without noise) and with Adam; its errors and convergence
curves complete the study.
"""

from __future__ import annotations

import csv
import io
from collections.abc import Callable
from pathlib import Path

import numpy as np

from harness.inverse.fit import fit_by_rendering
from harness.inverse.output import plot_convergence
from harness.inverse.photometric import angular_error_deg, error_stats, photometric_stereo
from harness.jsonio import write_json
from harness.scene import model as m
from harness.text import fmt

#: The baseline of the study.
BASELINE = {"lights": 6, "slant_deg": 35.0, "kd": 0.7, "ks": 0.0, "n": 20.0, "noise": 0.0}
#: True material and wrong start of the material fit.
FIT_TRUTH = {"kd": (0.6, 0.5, 0.4), "ks": (0.3, 0.3, 0.3), "n": 20.0}
FIT_START = {"kd": (0.3, 0.3, 0.3), "ks": (0.1, 0.1, 0.1), "n": 5.0}
COLUMNS = ("factor", "value", "solver", "mean_deg", "median_deg", "p95_deg", "valid_fraction", "flagged_p95_deg",
           "all_mean_deg", "all_p95_deg", "albedo_error", "condition_median", "pixels")


def ring(count: int, slant_deg, axis=(0.0, 0.0, 1.0), phase: float = 0.3) -> np.ndarray:
    """``count`` unit directions ``slant_deg`` off ``axis``, evenly spaced in azimuth (starting at ``phase``).

    ``slant_deg`` may be a sequence, cycled over the lights (e.g. alternating slants).
    """
    axis = np.asarray(axis, dtype=np.float64) / np.linalg.norm(axis)
    helper = np.array([1.0, 0.0, 0.0]) if abs(axis[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    u = np.cross(axis, helper)
    u /= np.linalg.norm(u)
    v = np.cross(axis, u)
    azimuth = phase + 2 * np.pi * np.arange(count) / count
    slant = np.radians(np.resize(np.asarray(slant_deg, dtype=np.float64), count))[:, None]
    return (np.cos(slant) * axis + np.sin(slant) * (np.cos(azimuth)[:, None] * u + np.sin(azimuth)[:, None] * v))


def tilted_plane(tilt_deg: float) -> np.ndarray:
    """Three unit directions in the x-z plane (40° apart), the middle one tilted ``tilt_deg`` out of it."""
    a = np.radians(40.0)
    t = np.radians(tilt_deg)
    return np.array([[-np.sin(a), 0.0, np.cos(a)], [0.0, np.sin(t), np.cos(t)], [np.sin(a), 0.0, np.cos(a)]])


class SphereRenders:
    """Mitsuba renders of the study's scenes, one directional light at a time, cached.

    The scenes: a unit sphere seen from (0, 0, 5), or (``floor=True``) a sphere of radius 0.8 above a floor
    with shadows on. Lights have intensity 1, so the albedo of photometric stereo is ``kd``.
    """

    def __init__(self, width: int = 64, height: int = 48):
        self.camera = m.Camera(origin=(0.0, 0.0, 5.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=35.0,
                               width=width, height=height)
        self.floor_camera = m.Camera(origin=(0.0, 4.0, 5.0), target=(0.0, 0.4, 0.0), up=(0.0, 1.0, 0.0),
                                     fov=45.0, width=width, height=height)
        self._cache: dict = {}

    def scene(self, kd, ks, n, to_light, *, ka=0.0, ambient=0.0, floor=False) -> m.Scene:
        """The scene with one directional light shining from ``to_light`` (towards the light)."""
        material = m.Material("surface", ka=(ka,) * 3, kd=tuple(np.broadcast_to(kd, 3).tolist()),
                              ks=tuple(np.broadcast_to(ks, 3).tolist()), n=float(n))
        light = m.DirectionalLight(intensity=(1.0, 1.0, 1.0), shadows=floor,
                                   direction=tuple(float(c) for c in -np.asarray(to_light)))
        if floor:
            objects = (m.Rectangle(name="floor", material="surface", smooth=True, index=0, size=(6.0, 6.0)),
                       m.Sphere(name="ball", material="surface", smooth=True, index=1, center=(0.0, 1.0, 0.0),
                                radius=0.8))
        else:
            objects = (m.Sphere(name="ball", material="surface", smooth=True, index=0, radius=1.0),)
        return m.Scene(name="inverse-study", file=Path("<inverse-study>"),
                       camera=self.floor_camera if floor else self.camera, ambient=(ambient,) * 3,
                       materials={"surface": material}, objects=objects, lights=(light,))

    def images(self, directions, *, kd=BASELINE["kd"], ks=0.0, n=BASELINE["n"], ka=0.0, ambient=0.0,
               floor=False):
        """(K, H, W, 3) images for the directions, and the last render's AOVs (geometry is shared)."""
        from harness.mitsuba.render import render_scene

        stack, aovs = [], None
        for direction in np.asarray(directions, dtype=np.float64):
            key = (np.round(direction, 12).tobytes(), np.asarray(kd).tobytes(), ks, n, ka, ambient, floor)
            if key not in self._cache:
                result = render_scene(self.scene(kd, ks, n, direction, ka=ka, ambient=ambient, floor=floor))
                self._cache[key] = (result.rgb.astype(np.float64), result.aovs)
            rgb, aovs = self._cache[key]
            stack.append(rgb)
        return np.stack(stack), aovs


def _evaluate(images, directions, aovs, *, kd, noise, seed, solver: str, where=None, **options) -> dict:
    """Photometric stereo on noisy copies of ``images``; statistics over the recoverable pixels.

    The solver is told the noise level (``noise_sigma = noise``) unless ``options`` says otherwise.
    """
    rng = np.random.default_rng(seed)
    noisy = images + rng.normal(scale=noise, size=images.shape) if noise > 0 else images
    covered = aovs["object_id"] > 0 if where is None else where
    truth = aovs["normal"].astype(np.float64)
    unit = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    recoverable = covered & ((np.einsum("hwi,ki->khw", truth, unit) > 0).sum(axis=0) >= 3)
    if solver == "plain":
        options["max_rejections"] = 0
    options.setdefault("noise_sigma", noise)
    result = photometric_stereo(noisy, directions, mask=covered, **options)
    errors = angular_error_deg(result.normals, truth)
    valid = recoverable & result.valid
    stats = error_stats(errors, valid)
    flagged = error_stats(errors, recoverable & ~result.valid)
    everything = error_stats(errors, recoverable)
    albedo = np.abs(result.albedo - np.asarray(kd)) / np.asarray(kd)
    return {"mean_deg": stats["mean"], "median_deg": stats["median"], "p95_deg": stats["p95"],
            "valid_fraction": float(valid.sum() / max(recoverable.sum(), 1)), "flagged_p95_deg": flagged["p95"],
            "all_mean_deg": everything["mean"], "all_p95_deg": everything["p95"],
            "albedo_error": float(np.median(albedo[valid])) if valid.any() else float("nan"),
            "condition_median": float(np.median(result.condition[valid])) if valid.any() else float("nan"),
            "pixels": int(recoverable.sum())}


def _mean_stats(stats: list[dict]) -> dict:
    """Average the statistics of one configuration over noise seeds (NaN where every seed has NaN)."""
    out = dict(stats[0])
    for key in stats[0]:
        values = np.array([s[key] for s in stats], dtype=np.float64)
        if key != "pixels" and np.isfinite(values).any():
            out[key] = float(np.nanmean(values))
    return out


def accuracy_study(out_dir: str | Path, quick: bool = True, *,
                   progress: Callable[[str], None] | None = None) -> dict:
    """Measure normal and material recovery against ground truth; write a table, a plot and JSON/CSV.

    Parameters
    ----------
    out_dir : str or Path
        Folder for ``accuracy.json``, ``accuracy.csv``, ``accuracy.md``, ``accuracy.png`` and
        ``fit_convergence.png``.
    quick : bool
        64x48 images, one noise seed and shorter fits (about half a minute); otherwise 128x96, three
        seeds, more factor values and longer fits.
    progress : callable, optional
        Called with a short message per stage.

    Returns
    -------
    dict
        ``rows`` (one dict per configuration, keys :data:`COLUMNS`), ``fits`` (material-fit errors),
        ``markdown`` (both tables), ``setup`` and ``files``.
    """
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    say = progress or (lambda message: None)
    width, height = (64, 48) if quick else (128, 96)
    seeds = (0,) if quick else (0, 1, 2)
    renders = SphereRenders(width, height)
    base_lights = ring(BASELINE["lights"], BASELINE["slant_deg"])
    kd = BASELINE["kd"]
    rows: list[dict] = []

    def add(factor, value, solver, images, directions, aovs, *, noise=0.0, material_kd=kd, **options):
        stats = _mean_stats([_evaluate(images, directions, aovs, kd=material_kd, noise=noise, seed=s,
                                      solver=solver, **options) for s in seeds])
        rows.append({"factor": factor, "value": value, "solver": solver, **stats})

    say("noise")
    images, aovs = renders.images(base_lights)
    noise_levels = (0.0, 0.005, 0.01, 0.02, 0.05) if quick else (0.0, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1)
    for sigma in noise_levels:
        add("noise", sigma, "robust", images, base_lights, aovs, noise=sigma)
    say("number of lights")
    for count in (3, 4, 6, 8, 12):
        directions = ring(count, BASELINE["slant_deg"])
        images, aovs = renders.images(directions)
        add("lights", count, "robust", images, directions, aovs, noise=0.01)
    say("specular coefficient and exponent")
    for ks in ((0.0, 0.01, 0.05, 0.1, 0.3, 0.6) if quick else (0.0, 0.01, 0.02, 0.05, 0.1, 0.2, 0.3, 0.6)):
        images, aovs = renders.images(base_lights, ks=ks)
        for solver in ("robust", "plain"):
            add("ks (n=20)", ks, solver, images, base_lights, aovs)
    for n in ((1.0, 5.0, 20.0, 100.0, 1000.0) if quick else (1.0, 2.0, 5.0, 10.0, 20.0, 50.0, 100.0, 1000.0, 1e4)):
        images, aovs = renders.images(base_lights, ks=0.3, n=n)
        for solver in ("robust", "plain"):
            add("n (ks=0.3)", n, solver, images, base_lights, aovs)
    say("stability")
    for slant in (60.0, 75.0, 85.0):
        directions = ring(BASELINE["lights"], slant)
        images, aovs = renders.images(directions)
        add("grazing slant (deg)", slant, "robust", images, directions, aovs)
    for tilt in (0.0, 1.0, 5.0, 15.0):
        directions = tilted_plane(tilt)
        images, aovs = renders.images(directions)
        add("coplanar tilt (deg), σ=0.01", tilt, "robust", images, directions, aovs, noise=0.01)
    floor_lights = ring(BASELINE["lights"], 40.0, axis=(0.0, 1.0, 0.0))
    images, aovs = renders.images(floor_lights, floor=True)
    floor_pixels = aovs["object_id"] == 1
    add("cast shadows (floor, σ=0.01)", "shadow test", "robust", images, floor_lights, aovs, where=floor_pixels,
        noise=0.01)
    add("cast shadows (floor, σ=0.01)", "no shadow test", "robust", images, floor_lights, aovs, where=floor_pixels,
        noise=0.01, noise_sigma=0.0, shadow_threshold=0.0)
    # One slant for every light makes N_z and the ambient term indistinguishable; alternating slants do not.
    for label, directions in (("one slant", base_lights), ("slants 20°/50°", ring(BASELINE["lights"], (20.0, 50.0)))):
        images, aovs = renders.images(directions, ka=1.0, ambient=0.1)
        add(f"ambient 0.1, σ=0.01, {label}", "known", "robust", images, directions, aovs, noise=0.01, ambient=0.1)
        add(f"ambient 0.1, σ=0.01, {label}", "estimated", "robust", images, directions, aovs, noise=0.01,
            ambient="estimate")

    say("material fit")
    fits, fit_rows = _material_fits(renders, quick)
    plot_convergence(out / "fit_convergence.png", fits)
    _plot(out / "accuracy.png", rows)
    markdown = _markdown(rows, fit_rows, width, height, len(seeds))
    setup = {"width": width, "height": height, "seeds": list(seeds), "baseline": BASELINE,
             "fit_truth": FIT_TRUTH, "fit_start": FIT_START}
    write_json(out / "accuracy.json", {"rows": rows, "fits": fit_rows, "setup": setup})
    (out / "accuracy.csv").write_text(_csv(rows))
    (out / "accuracy.md").write_text(markdown)
    files = ["accuracy.json", "accuracy.csv", "accuracy.md", "accuracy.png", "fit_convergence.png"]
    return {"rows": rows, "fits": fit_rows, "markdown": markdown, "setup": setup, "files": files}


def _material_fits(renders: SphereRenders, quick: bool):
    """Fit kd, ks, n of the sphere from :data:`FIT_START` by LM (σ = 0 and 0.01) and by Adam (σ = 0)."""
    light = ring(1, 30.0, phase=2.5)[0]
    truth_scene = renders.scene(FIT_TRUTH["kd"], FIT_TRUTH["ks"], FIT_TRUTH["n"], light)
    clean, _ = renders.images([light], kd=np.array(FIT_TRUTH["kd"]), ks=FIT_TRUTH["ks"][0], n=FIT_TRUTH["n"])
    noisy = clean[0] + np.random.default_rng(0).normal(scale=0.01, size=clean[0].shape)
    fits, fit_rows = {}, []
    for label, target, method, iterations in (("LM, σ=0", clean[0], "lm", 30), ("LM, σ=0.01", noisy, "lm", 30),
                                              ("Adam, σ=0", clean[0], "adam", 300 if quick else 1000)):
        fit = fit_by_rendering(target, truth_scene, params=("kd", "ks", "n"), method=method, init=FIT_START,
                               truth=FIT_TRUTH, iterations=iterations)
        fits[label] = fit
        errors = fit.final_errors()
        fit_rows.append({"fit": label, "iterations": fit.iterations, "seconds": fit.seconds,
                         "kd_error": errors["kd"], "ks_error": errors["ks"], "n_error": errors["n"],
                         "final_loss": fit.history["loss"][-1], "n": fit.values["n"]})
    return fits, fit_rows


def _csv(rows: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return buffer.getvalue()


def _markdown(rows: list[dict], fit_rows: list[dict], width: int, height: int, seeds: int) -> str:
    head = ("| factor | value | solver | mean ° | median ° | p95 ° | valid | flagged p95 ° | all: mean ° | "
            "all: p95 ° | albedo err | cond | pixels |")
    lines = [f"Normal recovery by photometric stereo, {width}x{height} Mitsuba renders of a sphere "
             f"({seeds} noise seed{'s' if seeds > 1 else ''}). Errors over the recoverable pixels (>= 3 lights in "
             "front) marked valid; 'flagged': those marked invalid; 'all': every recoverable pixel, ignoring the "
             "flags; albedo err: median relative error of kd; cond: median condition number.", "",
             head, "|" + "---|" * len(COLUMNS)]
    for r in rows:
        lines.append("| " + " | ".join(fmt(r[c], 3) for c in COLUMNS) + " |")
    lines += ["", "Material fit by differentiable rendering (relative errors; kd: worst channel).", "",
              "| fit | iterations | seconds | kd err | ks err | n err | fitted n | final loss |", "|" + "---|" * 8]
    for f in fit_rows:
        errors = " | ".join(fmt(f[k], 3) for k in ("kd_error", "ks_error", "n_error", "n", "final_loss"))
        lines.append(f"| {f['fit']} | {f['iterations']} | {f['seconds']:.1f} | {errors} |")
    return "\n".join(lines) + "\n"


def _plot(path: Path, rows: list[dict]) -> None:
    from harness.figures import figure as new_figure
    from harness.figures import save_figure

    panels = (("noise", "image noise σ", False), ("lights", "number of lights K (σ = 0.01)", False),
              ("ks (n=20)", "specular coefficient ks (n = 20)", False), ("n (ks=0.3)", "exponent n (ks = 0.3)", True))
    figure = new_figure((10, 7.5), dpi=100, layout="tight")
    axes = figure.subplots(2, 2)
    for axis, (factor, label, log_x) in zip(axes.ravel(), panels, strict=True):
        for solver, colour in (("robust", "C0"), ("plain", "C2")):
            picked = [r for r in rows if r["factor"] == factor and r["solver"] == solver]
            if not picked:
                continue
            x = [r["value"] for r in picked]
            # Every recoverable pixel, flagged or not: the plain solver flags more, so valid-only would flatter it.
            axis.plot(x, [max(r["all_mean_deg"], 1e-7) for r in picked], "-o", color=colour, label=f"{solver}: mean")
            axis.plot(x, [max(r["all_p95_deg"], 1e-7) for r in picked], "--s", color=colour, alpha=0.6,
                      label=f"{solver}: p95")
        axis.set_yscale("log")
        if log_x:
            axis.set_xscale("log")
        axis.set(xlabel=label, ylabel="normal error, all recoverable pixels (°)")
        axis.grid(True, which="both", alpha=0.3)
        axis.legend(fontsize=8)
    save_figure(figure, path)
