"""The scene's lighting packed into the kernels' rows (:mod:`harness.raster.layout`), in one dtype: materials per
object, lights, ambient, the eye and the constants the kernels compute with."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from harness.raster.layout import (
    DIRECTIONAL,
    L_ATTENUATION,
    L_AXIS,
    L_CONE,
    L_EXPONENT,
    L_INTENSITY,
    L_KIND,
    L_POS,
    L_SHADOWS,
    LIGHT_FIELDS,
    M_KA,
    M_KD,
    M_KS,
    M_MODEL,
    M_N,
    MATERIAL_FIELDS,
    MODEL_CODES,
    POINT,
    SPOT,
)
from harness.raster.shadows import BVH
from harness.registry import cone_edge, kernel_for
from harness.scene import model as m


@dataclass(frozen=True)
class ShadingInputs:
    """The scene's lighting in kernel form, in one dtype.

    ``materials`` (O, :data:`~harness.raster.layout.MATERIAL_FIELDS`): each object's material row, with its
    specular model's code (:data:`~harness.raster.layout.MODEL_CODES`); ``lights`` (L,
    :data:`~harness.raster.layout.LIGHT_FIELDS`); ``ambient`` (3,); ``eye`` (3,); ``consts`` = (0, ½, 1, 2, the scene's
    length unit, :meth:`~harness.scene.model.Scene.length_unit`, a power of two);
    ``bvh`` for lights with shadows (None when no light casts shadows).
    """

    materials: np.ndarray
    lights: np.ndarray
    ambient: np.ndarray
    eye: np.ndarray
    consts: np.ndarray
    bvh: BVH | None


def _light_direction(light: m.Light, index: int) -> np.ndarray:
    length = float(np.linalg.norm(light.direction))
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"lights[{index}].direction: must be a non-zero finite vector (it has no direction), "
                         f"got {tuple(light.direction)}")
    return np.asarray(light.direction, dtype=np.float64) / length


def pack_lights(lights: tuple[m.Light, ...], dtype) -> np.ndarray:
    """The lights as light rows (:mod:`harness.raster.layout`) of ``dtype``.

    Raises ``ValueError`` naming the light for a zero or non-finite direction (the scene loader rejects
    those; scenes built in code may not).
    """
    rows = np.zeros((len(lights), LIGHT_FIELDS))
    for index, (row, light) in enumerate(zip(rows, lights, strict=True)):
        row[L_SHADOWS] = float(light.shadows)
        row[L_INTENSITY:L_INTENSITY + 3] = light.intensity
        if isinstance(light, m.DirectionalLight):
            row[L_KIND] = DIRECTIONAL
            row[L_AXIS:L_AXIS + 3] = -_light_direction(light, index)
            continue
        row[L_KIND] = SPOT if isinstance(light, m.SpotLight) else POINT
        row[L_POS:L_POS + 3] = light.position
        row[L_ATTENUATION:L_ATTENUATION + 3] = light.attenuation
        if isinstance(light, m.SpotLight):
            row[L_AXIS:L_AXIS + 3] = _light_direction(light, index)
            row[L_CONE] = cone_edge(light.cutoff)
            row[L_EXPONENT] = light.exponent
    return rows.astype(dtype)


def shading_inputs(scene: m.Scene, dtype, bvh: BVH | None) -> ShadingInputs:
    """Materials (per object, in ``scene.objects`` order), lights, ambient and eye of ``scene`` in ``dtype``."""
    materials = np.zeros((len(scene.objects), MATERIAL_FIELDS))
    for row, mat in zip(materials, map(scene.material_of, scene.objects), strict=True):
        row[M_KA:M_KA + 3], row[M_KD:M_KD + 3], row[M_KS:M_KS + 3] = mat.ka, mat.kd, mat.ks
        row[M_N], row[M_MODEL] = mat.n, kernel_for("the rasterizer", MODEL_CODES, mat.model)
    return ShadingInputs(materials.astype(dtype), pack_lights(scene.lights, dtype),
                         np.asarray(scene.ambient, dtype=dtype), np.asarray(scene.camera.origin, dtype=dtype),
                         np.array([0.0, 0.5, 1.0, 2.0, scene.length_unit()], dtype=dtype), bvh)
