"""The seed's model at chosen surface points, as each backend computes it, and the float64 oracle there.

Every evaluator returns the three terms of the model as an (N, 3, 3) float64 array: [point, term, channel]
with terms (ambient, diffuse, specular). Each backend is compared with the oracle *at its own inputs*:

- :func:`raster_terms`: the rasterizer's shading kernel (:func:`harness.raster.shaders.shade_points`, the
  code its flat, Gouraud and Phong shaders run) at given points and normals, in float32 or float64;
- :func:`mitsuba_terms`: the ``phong_integrator``'s ``sample`` (public Mitsuba API, no film in between)
  for camera rays aimed at given points; it returns Mitsuba's own float32 hit points and normals, at which
  the oracle is then evaluated;
- :func:`oracle_terms`: :func:`harness.shading.shade`, float64.
"""

from __future__ import annotations

import numpy as np

from harness.raster import inputs as kernel_inputs
from harness.raster import shaders
from harness.registry import TERMS
from harness.scene import model as m
from harness.shading import shade


def oracle_terms(scene: m.Scene, p_world: np.ndarray, n_world: np.ndarray, object_index: np.ndarray) -> np.ndarray:
    """The float64 oracle at points (N, 3) with normals (N, 3) on objects (N,), seen from the camera."""
    p_world = np.asarray(p_world, dtype=np.float64)
    out = np.zeros((len(p_world), 3, 3))
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    for obj in scene.objects:
        sel = np.asarray(object_index) == obj.index
        if sel.any():
            t = shade(p_world[sel], np.asarray(n_world)[sel], eye, scene.material_of(obj), scene.lights,
                      np.asarray(scene.ambient))
            out[sel] = np.stack([t.ambient, t.diffuse, t.specular], axis=1)
    return out


def raster_terms(scene: m.Scene, p_world: np.ndarray, n_world: np.ndarray, object_index: np.ndarray,
                 dtype: str) -> np.ndarray:
    """The rasterizer's shading kernel in ``dtype`` ("float32" or "float64"); no shadow rays."""
    inputs = kernel_inputs.shading_inputs(scene, np.dtype(dtype), None)
    terms = shaders.shade_points(p_world, n_world, n_world, np.asarray(object_index), inputs)
    return terms.astype(np.float64).reshape(-1, 3, 3)


def mitsuba_terms(scene: m.Scene, targets: np.ndarray) -> dict[str, np.ndarray]:
    """``phong_integrator.sample`` for camera rays from the eye through ``targets`` (N, 3).

    Returns ``terms`` (N, 3, 3), Mitsuba's hit ``position`` and ``normal`` (N, 3), ``object_index`` (N,)
    and ``hit`` (N,) bool, all float64 or int. Needs a JIT variant (``llvm_ad_rgb``/``cuda_ad_rgb``).
    """
    from harness.mitsuba.scene import scene_dict
    from harness.mitsuba.variant import select_variant

    variant = select_variant("auto")
    import drjit as dr
    import mitsuba as mi

    from harness.plugins.loading import load_dict

    if not dr.is_jit_v(mi.Float):
        raise RuntimeError(f"mitsuba_terms needs a JIT variant, got {variant!r}")
    mi_scene = load_dict(scene_dict(scene))
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    d = np.asarray(targets, dtype=np.float64) - eye
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    count = len(d)
    ray = mi.Ray3f(mi.Point3f(*(np.full(count, c) for c in eye)), mi.Vector3f(*d.T))
    sampler = mi.load_dict({"type": "independent"})
    sampler.seed(0, count)
    _, hit, aovs = mi_scene.integrator().sample(mi_scene, sampler, ray)
    names = mi_scene.integrator().aov_names()
    channels = {name: np.asarray(value, dtype=np.float64) for name, value in zip(names, aovs, strict=True)}
    terms = np.stack([np.stack([channels[f"{t}.{c}"] for c in "RGB"], axis=1)
                      for t in TERMS], axis=1)
    return {"terms": terms,
            "position": np.stack([channels[f"position.{c}"] for c in "XYZ"], axis=1),
            "normal": np.stack([channels[f"normal.{c}"] for c in "XYZ"], axis=1),
            "object_index": np.rint(channels["object_id"]).astype(np.int64) - 1,
            "hit": np.asarray(hit, dtype=bool)}
