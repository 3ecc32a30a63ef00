"""Fit material parameters (and vertex normals) by differentiable rendering through Mitsuba.

The scene is rendered with our ``phong_integrator`` and ``phong`` BSDF in an AD variant (``llvm_ad_rgb``
or ``cuda_ad_rgb``); the loss is the mean squared difference of the RGB image to the target, averaged over
the targets (one per scene, e.g. one per light). Two optimizers (:data:`METHODS`):

- ``adam``: ``mi.ad.Adam`` on reverse-mode gradients (``dr.backward`` through ``mi.render``). The learning
  rates decay exponentially from their start to ``final_lr_fraction`` of it, so the steps shrink instead
  of oscillating at the initial size. Works for any number of parameters (vertex normals), but crawls along
  the curved ``ks``-``n`` valley of the loss (a broad weak lobe mimics a narrow bright one).
- ``lm``: Levenberg-Marquardt on the image residuals, with the Jacobian from forward-mode AD (one
  ``mi.render`` per parameter component): converges in a handful of steps to the float32 rendering
  precision, for material parameters.

Does ``mi.render`` differentiate our integrator? Yes, in both modes. ``phong_integrator`` is a Python
``SamplingIntegrator`` without its own ``render_backward``/``render_forward``; ``mi.render`` then falls back
to Mitsuba's ``Integrator`` defaults, which re-render with AD enabled and propagate through everything the
render recorded: the integrator's Dr.Jit code, the BSDF's ``kd``, ``ks``, ``n`` (:mod:`plugins.phong`
derives its evaluation constants from them in ``parameters_changed``, inside the AD graph) and, on a mesh,
Mitsuba's interpolation of ``vertex_normals`` in ``compute_surface_interaction``. Forward mode needs the
seed gradient pushed into the scene before ``mi.render`` (``dr.enqueue`` + ``dr.traverse(ClearEdges)``),
because the BSDF's derived constants are edges outside the render's isolated AD scope. Since the phong
mode samples each pixel centre once, the gradient is the exact derivative of the image (no Monte Carlo
noise); ``tests/inverse/test_fit.py`` compares both modes with central finite differences.

Parameters fitted (:data:`FIT_PARAMETERS`):

- ``ka``, ``kd``, ``ks``: RGB, projected onto ``>= 0`` after each step;
- ``n``: optimized as ``log n`` (``n = exp(log n)`` stays positive and the step is relative);
- ``normals``: the per-vertex normals of the (single) mesh object with the fitted material, renormalized
  inside the graph (the gradient is tangential) and after each step. Needs ``geometry="mesh"`` and Adam.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from harness.inverse.optimize import (
    COLOR_PARAMETERS,
    RenderedScenes,
    adam,
    levenberg_marquardt,
    scene_values,
    to_variables,
)
from harness.scene import model as m
from harness.vocabulary import FIT_ITERATIONS, FIT_METHODS, FIT_PARAMETERS

#: Adam's initial step per parameter: reflectances in their own units, ``n`` in ``log n``, normals in
#: components of the unit vector.
DEFAULT_LEARNING_RATES = {"ka": 0.02, "kd": 0.02, "ks": 0.02, "n": 0.05, "normals": 0.01}
# Sensitivity ratio below which a parameter's effect is under float32 resolution (2^-23 ~ 1.2e-7, with margin).
_UNDETERMINED_RATIO = 1e-6
#: Optimizers: Adam on reverse-mode gradients, Levenberg-Marquardt on forward-mode Jacobians.
METHODS = FIT_METHODS
DEFAULT_ITERATIONS = FIT_ITERATIONS


@dataclass
class FitResult:
    """The outcome of :func:`fit_by_rendering`.

    Attributes
    ----------
    values, initial : dict
        Fitted and starting values: ``ka``/``kd``/``ks`` as ``[r, g, b]``, ``n`` as a float, ``normals`` as a
        ``(V, 3)`` array.
    history : dict of str to list
        ``loss`` per iteration (``iterations + 1`` entries: before each step and at the end) and the value
        of every fitted parameter at the same points (normals excepted: too large).
    errors : dict of str to list
        Per iteration, the error against ``truth`` (empty without it): :func:`parameter_error`.
    truth : dict or None
        The true values, if given.
    images : ndarray (K, H, W, 3)
        The renders with the fitted values, one per target.
    normal_map : ndarray (H, W, 3)
        The shading-normal AOV of the fitted render (world space).
    observed_vertices : ndarray of bool or None
        Vertices whose normal receives a gradient (only those can be recovered); None without normals.
    sensitivity : dict of str to float
        LM only: RMS image change per unit parameter change at the result (``n`` per unit ``log n``);
        0 flags a parameter the images do not determine (``n`` when ``ks = 0``).
    """

    values: dict
    initial: dict
    history: dict[str, list]
    errors: dict[str, list]
    truth: dict | None
    images: np.ndarray
    normal_map: np.ndarray
    observed_vertices: np.ndarray | None
    iterations: int
    seconds: float
    variant: str
    material: str
    method: str
    sensitivity: dict = field(default_factory=dict)
    learning_rates: dict = field(default_factory=dict)

    def undetermined(self) -> list[str]:
        """LM only: parameters whose sensitivity is below 1e-6 of the largest, i.e. whose effect on the
        image is under float32 resolution (``n`` when ``ks`` is 0): their fitted values mean nothing."""
        if not self.sensitivity:
            return []
        largest = max(self.sensitivity.values())
        return [name for name, value in self.sensitivity.items() if value < _UNDETERMINED_RATIO * largest]

    def final_errors(self) -> dict[str, float]:
        """The last entry of every error history."""
        return {name: values[-1] for name, values in self.errors.items()}

    def summary(self) -> dict:
        """A JSON-serialisable summary (no per-vertex arrays)."""
        def plain(values: dict) -> dict:
            return {k: v for k, v in values.items() if k != "normals"}

        return {"material": self.material, "values": plain(self.values), "initial": plain(self.initial),
                "truth": plain(self.truth) if self.truth else None, "final_errors": self.final_errors(),
                "loss": {"initial": self.history["loss"][0], "final": self.history["loss"][-1]},
                "iterations": self.iterations, "seconds": self.seconds, "variant": self.variant,
                "method": self.method, "sensitivity": self.sensitivity, "undetermined": self.undetermined(),
                "learning_rates": self.learning_rates}


def parameter_error(name: str, value, truth, observed=None) -> float:
    """Error of a fitted parameter against the truth.

    ``ka``/``kd``/``ks``: the largest relative error over the channels (absolute where the truth is 0);
    ``n``: the relative error; ``normals``: the mean angle in degrees over the ``observed`` vertices.
    """
    if name == "normals":
        from harness.inverse.photometric import angular_error_deg

        angles = angular_error_deg(np.asarray(value), np.asarray(truth))
        return float(np.nanmean(angles if observed is None else angles[observed]))
    value = np.atleast_1d(np.asarray(value, dtype=np.float64))
    truth = np.atleast_1d(np.asarray(truth, dtype=np.float64))
    scale = np.where(truth > 0, truth, 1.0)
    return float(np.max(np.abs(value - truth) / scale))


def _rgb_triple(value, name: str) -> list[float]:
    array = np.asarray(value, dtype=np.float64).ravel()
    if array.size == 1:
        array = np.repeat(array, 3)
    if array.size != 3 or not np.all(np.isfinite(array)) or np.any(array < 0):
        raise ValueError(f"{name}: expected a number or 3 numbers, finite and >= 0, got {value!r}")
    return array.tolist()


def _check_request(params, scenes, targets, material, geometry) -> tuple[list[str], str, list[m.Object]]:
    params = list(params)
    if not params or len(set(params)) != len(params) or any(p not in FIT_PARAMETERS for p in params):
        raise ValueError(f"params: expected distinct names out of {', '.join(FIT_PARAMETERS)}, got {params}")
    if len(targets) != len(scenes):
        raise ValueError(f"targets: {len(targets)} targets for {len(scenes)} scenes; give one target per scene")
    for scene, target in zip(scenes, targets, strict=True):
        expected = (scene.camera.height, scene.camera.width, 3)
        if target.shape != expected:
            raise ValueError(f"targets: a target has shape {target.shape}, its scene's camera renders {expected}")
    if not np.all(np.isfinite(targets)):
        raise ValueError("targets: contain NaN or infinite values")
    used = sorted({obj.material for obj in scenes[0].objects})
    if material is None:
        if len(used) != 1:
            raise ValueError(f"material: the scene uses materials {', '.join(used)}; name the one to fit")
        material = used[0]
    if material not in used:
        raise ValueError(f"material: {material!r} is not used by any object; the scene uses {', '.join(used)}")
    objects = [obj for obj in scenes[0].objects if obj.material == material]
    if "normals" in params:
        if geometry != "mesh":
            raise ValueError("geometry: fitting 'normals' needs geometry='mesh' (analytic shapes have no vertex "
                             "normals)")
        if len(objects) != 1:
            raise ValueError(f"params: fitting 'normals' needs exactly one object with material {material!r}, "
                             f"found {len(objects)}")
    return params, material, objects


def fit_by_rendering(
    targets,
    scenes: m.Scene | Sequence[m.Scene],
    *,
    params: Sequence[str] = ("kd", "ks", "n"),
    method: str | None = None,
    material: str | None = None,
    init: dict | None = None,
    truth: dict | None = None,
    iterations: int | None = None,
    learning_rates: dict | None = None,
    final_lr_fraction: float = 0.05,
    geometry: str = "analytic",
    variant: str = "llvm_ad_rgb",
    progress: Callable[[int, float], None] | None = None,
) -> FitResult:
    """Fit ``params`` of one material so that renders of ``scenes`` match ``targets``.

    Parameters
    ----------
    targets : array_like (H, W, 3) or (K, H, W, 3)
        Linear RGB target images, one per scene.
    scenes : Scene or sequence of Scene
        The scenes to render (same objects and camera; e.g. one per light). Their material gives the
        start values unless ``init`` overrides them.
    params : sequence of str
        Names out of :data:`FIT_PARAMETERS`.
    method : {"adam", "lm"}, optional
        ``"adam"``: ``mi.ad.Adam`` on reverse-mode gradients; ``"lm"``: Levenberg-Marquardt on
        forward-mode Jacobians (material parameters only: one render per parameter component).
        Default: ``"lm"``, or ``"adam"`` when fitting ``normals``.
    material : str, optional
        The material to fit; default: the only material the objects use.
    init : dict, optional
        Start values: ``ka``/``kd``/``ks`` a number or RGB, ``n`` a number > 0, ``normals`` a (V, 3) array.
    truth : dict, optional
        True values (same form) for the error history.
    iterations : int, optional
        Steps (>= 1); default 1000 for Adam (about what the ks-n valley needs), 30 for LM (which stops
        early once converged).
    learning_rates : dict, optional
        Adam's initial step per parameter, overriding :data:`DEFAULT_LEARNING_RATES`.
    final_lr_fraction : float
        Adam's learning rate at the last step as a fraction of the initial one, in (0, 1].
    geometry : {"analytic", "mesh"}
        As :func:`harness.mitsuba.render.render_scene`.
    variant : str
        A Mitsuba AD RGB variant.
    progress : callable, optional
        Called as ``progress(iteration, loss)`` after each step.

    Returns
    -------
    FitResult

    Raises
    ------
    ValueError
        Naming the parameter: unknown ``params`` or ``method``, a parameter no image depends on (kd without a
        light, ka without ambient light), mismatched ``targets``, an ambiguous ``material``, ``normals``
        without a mesh or with LM, a non-AD ``variant``, bad start values or options.
    """
    scenes = [scenes] if isinstance(scenes, m.Scene) else list(scenes)
    targets = np.asarray(targets, dtype=np.float64)
    if targets.ndim == 3:
        targets = targets[None]
    if targets.ndim != 4:
        raise ValueError(f"targets: expected (H, W, 3) or (K, H, W, 3), got shape {targets.shape}")
    params, material, objects = _check_request(params, scenes, targets, material, geometry)
    _check_reachable(params, scenes)
    if method is None:
        method = "adam" if "normals" in params else "lm"
    if method not in METHODS:
        raise ValueError(f"method: must be one of {', '.join(METHODS)}, got {method!r}")
    if method == "lm" and "normals" in params:
        raise ValueError("method: 'lm' needs one render per parameter component; fit 'normals' with 'adam'")
    if iterations is None:
        iterations = DEFAULT_ITERATIONS[method]
    if iterations < 1:
        raise ValueError(f"iterations: must be >= 1, got {iterations}")
    if not 0 < final_lr_fraction <= 1:
        raise ValueError(f"final_lr_fraction: must be in (0, 1], got {final_lr_fraction}")
    rates = dict(DEFAULT_LEARNING_RATES, **(learning_rates or {}))
    if any(not (rates[p] > 0 and math.isfinite(rates[p])) for p in params):
        raise ValueError(f"learning_rates: must be finite and > 0, got {learning_rates}")

    from harness.mitsuba.variant import select_variant

    def check_variant(name: str) -> None:
        if "_ad_" not in name or not name.endswith("_rgb"):
            raise ValueError(f"variant: fitting needs an AD RGB variant such as 'llvm_ad_rgb', got {name!r}")

    if variant != "auto":
        check_variant(variant)  # before switching the process's variant
    chosen = select_variant(variant)
    check_variant(chosen)
    start_values = _start_values(params, scenes[0], material, objects, init)
    truth_values = _truth_values(params, truth, start_values) if truth is not None else None
    loaded = RenderedScenes(scenes, targets, objects, geometry)

    history: dict[str, list] = {"loss": [], **{p: [] for p in params if p != "normals"}}
    errors: dict[str, list] = {p: [] for p in params} if truth_values else {}

    def record(loss: float, values: dict, observed) -> None:
        history["loss"].append(loss)
        for name in params:
            if name != "normals":
                history[name].append(values[name])
            if truth_values:
                errors[name].append(parameter_error(name, values[name], truth_values[name], observed))

    started = time.perf_counter()
    observed, sensitivity = None, {}
    if method == "adam":
        final, observed = adam(loaded, start_values, iterations, rates, final_lr_fraction, record, progress)
    else:
        final, sensitivity = levenberg_marquardt(loaded, start_values, iterations, record, progress)
    images = loaded.final(scene_values(to_variables(final)))
    normal_map = loaded.normal_map(scene_values(to_variables(final)))
    record(float(np.mean(np.mean((images - targets) ** 2, axis=(1, 2, 3)))), final, observed)
    return FitResult(values=final, initial=start_values, history=history, errors=errors, truth=truth_values,
                     images=images, normal_map=normal_map, observed_vertices=observed,
                     iterations=len(history["loss"]) - 1, seconds=time.perf_counter() - started, variant=chosen,
                     material=material, method=method, sensitivity=sensitivity,
                     learning_rates={p: rates[p] for p in params} if method == "adam" else {})


def _check_reachable(params, scenes: list[m.Scene]) -> None:
    """A parameter that no image depends on stops Dr.Jit's differentiation with an error ("the argument does
    not depend on the input variable(s)"): refuse it first, saying why."""
    lit = any(any(light.intensity) for scene in scenes for light in scene.lights)
    ambient = any(any(scene.ambient) for scene in scenes)
    for name in params:
        if name != "ka" and not lit:
            raise ValueError(f"params: {name} cannot change the images: no scene has a light of non-zero "
                             f"intensity, and {name} shapes direct light only")
        if name == "ka" and not ambient:
            raise ValueError("params: ka cannot change the images: no scene has a non-zero ambient intensity")


def _start_values(params, scene: m.Scene, material: str, objects, init: dict | None) -> dict:
    init = dict(init or {})
    unknown = sorted(set(init) - set(params))
    if unknown:
        raise ValueError(f"init: {', '.join(unknown)} not among the fitted params {', '.join(params)}")
    base = scene.materials[material]
    values = {}
    for name in params:
        if name in COLOR_PARAMETERS:
            values[name] = _rgb_triple(init.get(name, getattr(base, name)), f"init[{name!r}]")
        elif name == "n":
            exponent = float(init.get("n", base.n))
            if not (math.isfinite(exponent) and exponent > 0):
                raise ValueError(f"init['n']: the exponent is fitted as log n and must start > 0, got {exponent}")
            values["n"] = exponent
        else:
            values["normals"] = _normals(init.get("normals", objects[0].triangulate().n_world), objects[0],
                                         "init['normals']")
    return values


def _truth_values(params, truth: dict, start: dict) -> dict:
    missing = [p for p in params if p not in truth]
    if missing:
        raise ValueError(f"truth: lacks {', '.join(missing)}; give a true value for every fitted parameter")
    out = {}
    for name in params:
        if name in COLOR_PARAMETERS:
            out[name] = _rgb_triple(truth[name], f"truth[{name!r}]")
        elif name == "n":
            out["n"] = float(truth["n"])
        else:
            normals = np.asarray(truth["normals"], dtype=np.float64)
            if normals.shape != start["normals"].shape:
                raise ValueError(f"truth['normals']: expected shape {start['normals'].shape}, got {normals.shape}")
            out["normals"] = normals
    return out


def _normals(value, obj: m.Object, name: str) -> np.ndarray:
    normals = np.asarray(value, dtype=np.float64)
    count = len(obj.triangulate().p_world)
    if normals.shape != (count, 3):
        raise ValueError(f"{name}: expected ({count}, 3) vertex normals for {obj.name!r}, got {normals.shape}")
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    if not np.all(np.isfinite(length) & (length > 0)):
        raise ValueError(f"{name}: every normal must be finite and non-zero")
    return normals / length
