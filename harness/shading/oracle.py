"""The Phong illumination model of the seed, written once, plainly, in float64.

For a surface point with unit normal N, unit direction V to the viewer and unit direction L to a light:

    I = ka·Ia + Σ_lights Ip·att·(kd·cosθ + ks·cosⁿα),   cosθ = N·L,   cosα = R·V,   R = 2(N·L)N − L

- a light with cosθ <= 0 (behind the surface) contributes nothing, neither diffuse nor specular;
- the specular factor is cosⁿα where cosα > 0 and 0 elsewhere (so n = 0 gives 1 on the lobe's side);
  a material with ``model = "blinn-phong"`` uses cosⁿβ instead, cosβ = N·H with the half vector
  H = unit(L + V), likewise 0 where cosβ <= 0, and 0 where L = −V (no half vector);
- ``att`` = 1/(c0 + c1·d + c2·d²) for point and spot lights, 1 for directional lights;
- a spot light multiplies by cosψ^e inside its cone (ψ <= cutoff) and by 0 outside, ψ being the angle
  between its axis and the ray from the light to the point (the seed's Figure 9-7);
- a point exactly at a point or spot light's position has no direction to it and receives nothing from it;
  a zero coefficient (kd, ks) or factor (cosⁿα = 0) gives an exact 0, even where Ip·att overflowed.

cosⁿα is evaluated as exp(n·log1p(−|R−V|²/2)): for unit R and V, 1 − cosα = |R−V|²/2 exactly, and this
form keeps full relative precision when α is small and n is huge (the naive pow loses it to the rounding
of cosα near 1); cosⁿβ likewise as exp(n·log1p(−|N−H|²/2)). The Dr.Jit plugins and the rasterizer kernels
restate these lines; their tests compare against this module.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from harness.registry import TERMS, cone_edge, kernel_for  # the one cone edge, shared with the plugin and the kernels
from harness.scene import model as m


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("...i,...i->...", a, b)


def _normalize(v: np.ndarray) -> np.ndarray:
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def specular_power(r: np.ndarray, v: np.ndarray, n: float) -> np.ndarray:
    """cosⁿα for unit vectors R, V (…,3): 0 where cosα <= 0, stable for any n >= 0."""
    half_sq = 0.5 * _dot(r - v, r - v)  # = 1 − cosα, no cancellation
    out = np.zeros(half_sq.shape)
    lobe = half_sq < 1.0
    with np.errstate(divide="ignore"):
        out[lobe] = np.exp(n * np.log1p(-half_sq[lobe])) if n > 0 else 1.0
    return out


def half_vector_power(normal: np.ndarray, to_light: np.ndarray, view: np.ndarray, n: float) -> np.ndarray:
    """Blinn-Phong's cosⁿβ, cosβ = N·H, H = unit(L + V), for unit N, L, V (…,3): 0 where cosβ <= 0 and where
    L + V = 0 (no half vector), stable for any n >= 0 (1 − cosβ = |N − H|²/2, as :func:`specular_power`)."""
    total = to_light + view
    length = np.linalg.norm(total, axis=-1, keepdims=True)
    defined = length[..., 0] > 0
    with np.errstate(invalid="ignore", divide="ignore"):
        half = total / length
    return np.where(defined, specular_power(np.where(defined[..., None], half, 0.0), normal, n), 0.0)


def mirror_power(normal: np.ndarray, to_light: np.ndarray, view: np.ndarray, cos_theta: np.ndarray,
                 n: float) -> np.ndarray:
    """Phong's cosⁿα, cosα = R·V, R = 2(N·L)N − L, for unit N, L, V and cosθ = N·L."""
    mirror = 2.0 * cos_theta[..., None] * normal - to_light
    return specular_power(mirror, view, n)


#: Each specular model's factor: ``factor(N, L, V, cosθ, n)`` for unit N, L, V and cosθ = N·L.
SPECULAR_FACTORS = {"phong": mirror_power,
                    "blinn-phong": lambda normal, to_light, view, _cos_theta, n: half_vector_power(normal, to_light,
                                                                                                   view, n)}


def specular_factor(material: m.Material, normal: np.ndarray, to_light: np.ndarray, view: np.ndarray,
                    cos_theta: np.ndarray) -> np.ndarray:
    """The specular factor of ``material``'s model (:data:`SPECULAR_FACTORS`) for unit N, L, V and cosθ = N·L."""
    factor = kernel_for("the oracle", SPECULAR_FACTORS, material.model)
    return factor(normal, to_light, view, cos_theta, material.n)


def _cone_power(one_minus_cos: np.ndarray, exponent: float) -> np.ndarray:
    """cosψ^e from h = 1 − cosψ, as cosⁿα: exp(e·log1p(−h)) where cosψ > 0, else 0 (1 everywhere for e = 0).

    From h, not cosψ: log(cosψ) of a float64 cosψ near 1 carries its absolute rounding (1e-16), 1e-10
    relative after e = 1e6.
    """
    if exponent == 0:
        return np.ones_like(one_minus_cos)
    positive = one_minus_cos < 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(positive, np.exp(exponent * np.log1p(-np.where(positive, one_minus_cos, 0.0))), 0.0)


def light_at(light: m.Light, p_world: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Unit direction to the light (N,3), the intensity arriving there (N,3) and the distance (N,).

    The intensity includes attenuation and the spot cone; the distance is inf for directional lights.
    """
    p_world = np.asarray(p_world, dtype=np.float64)
    intensity = np.asarray(light.intensity, dtype=np.float64)
    if isinstance(light, m.DirectionalLight):
        to_light = -_normalize(np.asarray(light.direction, dtype=np.float64))
        shape = p_world.shape[:-1]
        return (np.broadcast_to(to_light, p_world.shape).copy(), np.broadcast_to(intensity, p_world.shape).copy(),
                np.full(shape, np.inf))
    delta = np.asarray(light.position, dtype=np.float64) - p_world
    dist = np.linalg.norm(delta, axis=-1)
    c0, c1, c2 = light.attenuation
    # dist = 0 (the point is at the light): no direction (NaN) and, for c0 = 0, infinite attenuation.
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        to_light = delta / dist[..., None]
        scale = 1.0 / (c0 + c1 * dist + c2 * dist * dist)
    if isinstance(light, m.SpotLight):
        axis = _normalize(np.asarray(light.direction, dtype=np.float64))
        # 1 − cosψ = |axis + L|²/2 (ψ between the axis and −L) without cancellation. Inside the cone:
        # ψ <= cutoff  <=>  1 − cosψ <= 1 − cos(cutoff); not cosψ >= cos(cutoff), since cos(radians(90))
        # is 6e-17, which would put ψ = 90° exactly outside.
        one_minus_cos = 0.5 * _dot(axis + to_light, axis + to_light)
        inside = one_minus_cos <= cone_edge(light.cutoff)
        with np.errstate(invalid="ignore"):
            scale = scale * np.where(inside, _cone_power(one_minus_cos, light.exponent), 0.0)
    with np.errstate(invalid="ignore", over="ignore"):
        return to_light, intensity * scale[..., None], dist


@dataclass(frozen=True)
class ShadingTerms:
    """The three terms of the model per point (N,3 each); ``total`` is their sum."""

    ambient: np.ndarray
    diffuse: np.ndarray
    specular: np.ndarray

    @property
    def total(self) -> np.ndarray:
        return self.ambient + self.diffuse + self.specular


Visibility = Callable[[m.Light, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def shade(
    p_world: np.ndarray,
    n_world: np.ndarray,
    eye: np.ndarray,
    material: m.Material,
    lights: tuple[m.Light, ...],
    ambient: np.ndarray,
    *,
    visibility: Visibility | None = None,
) -> ShadingTerms:
    """Evaluate the seed's model at points ``p_world`` with normals ``n_world`` seen from ``eye``.

    Parameters
    ----------
    p_world, n_world : (N, 3) arrays
        World-space positions and normals (normalised here).
    eye : (3,) array
        The viewer's position; V = normalize(eye − p).
    material, lights, ambient
        From the scene model; ``ambient`` is the seed's Ia.
    visibility : callable, optional
        ``visibility(light, p_world, to_light, dist) -> (N,) bool`` for lights with ``shadows = true``.

    Examples
    --------
    >>> import numpy as np
    >>> from harness.scene import Material, DirectionalLight
    >>> mat = Material("m", ka=(0.1,) * 3, kd=(0.5,) * 3, ks=(0.0,) * 3, n=1)
    >>> sun = DirectionalLight(intensity=(1.0,) * 3, shadows=False, direction=(0.0, 0.0, -1.0))
    >>> t = shade(np.array([[0.0, 0, 0]]), np.array([[0.0, 0, 1]]), np.array([0.0, 0, 5]), mat, (sun,), np.ones(3))
    >>> t.total[0].round(3).tolist()
    [0.6, 0.6, 0.6]
    """
    p_world = np.asarray(p_world, dtype=np.float64)
    normal = _normalize(np.asarray(n_world, dtype=np.float64))
    view = _normalize(np.asarray(eye, dtype=np.float64) - p_world)
    ka, kd, ks = (np.asarray(c, dtype=np.float64) for c in (material.ka, material.kd, material.ks))
    amb = np.broadcast_to(ka * np.asarray(ambient, dtype=np.float64), p_world.shape).copy()
    diffuse = np.zeros(p_world.shape)
    specular = np.zeros(p_world.shape)
    for light in lights:
        to_light, intensity, dist = light_at(light, p_world)
        cos_theta = _dot(normal, to_light)
        lit = cos_theta > 0  # False where the point is at the light (cos_theta is NaN)
        if light.shadows and visibility is not None:
            lit &= visibility(light, p_world, to_light, dist)
        spec = specular_factor(material, normal, to_light, view, cos_theta)
        diffuse += arriving(lit, intensity, kd * cos_theta[..., None])
        specular += arriving(lit, intensity, ks * spec[..., None])
    return ShadingTerms(amb, diffuse, specular)


def arriving(lit: np.ndarray, intensity: np.ndarray, factor: np.ndarray) -> np.ndarray:
    """intensity × factor where ``lit`` and factor > 0, else exactly 0 (never inf × 0 = NaN)."""
    with np.errstate(invalid="ignore", over="ignore"):
        return np.where(lit[..., None] & (factor > 0), intensity * factor, 0.0)


def shade_pixels(scene: m.Scene, p_world: np.ndarray, n_world: np.ndarray, object_id: np.ndarray,
                 *, visibility: Visibility | None = None) -> ShadingTerms:
    """The model for a whole image given per-pixel geometry (e.g. a renderer's AOVs).

    ``object_id`` (H,W) is object index + 1 (0 = background, left black); ``p_world`` and ``n_world``
    (H,W,3). Each object is shaded with its material, seen from the camera origin.
    """
    object_id = np.rint(np.asarray(object_id)).astype(np.int64)
    shape = object_id.shape + (3,)
    out = {k: np.zeros(shape) for k in TERMS}
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    for obj in scene.objects:
        sel = object_id == obj.index + 1
        if not sel.any():
            continue
        terms = shade(p_world[sel], n_world[sel], eye, scene.material_of(obj), scene.lights,
                      np.asarray(scene.ambient), visibility=visibility)
        for k in out:
            out[k][sel] = getattr(terms, k)
    return ShadingTerms(**out)
