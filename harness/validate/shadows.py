"""Shadows as a region: where each light with ``shadows = true`` is blocked in the reference, and whether a
renderer's image has those shadows, lacks them, or has them elsewhere.

:func:`shadow_aovs` gives a reference its per-light shadow AOVs ``shadow.<k>``: 1 where light k casts shadows,
would light the point (N·L > 0 and light arrives: inside the cone, attenuation > 0) and the oracle's float64
shadow ray (:mod:`harness.shading.visibility`, against the reference's own geometry) is blocked; computed from
the reference's ``position`` and ``normal`` AOVs. Pixels whose answer a float32 renderer may decide either way
(:func:`harness.shading.visibility.uncertain_visibility`) are left out of the region and of ``lit``.

:func:`shadow_findings` classifies, per light, each pixel the light reaches as shadowed or lit *in the image*:
closer to our rasterizer's render without that light than to the one with it unblocked; our own image of the
same method, classified alike, says where the shadow should be. That names "shadows missing", "shadows where
the reference has none" or "shadow boundary shifted".
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from harness.scene import model as m

#: A light's contribution matters at a pixel when it is at least this share of the image's peak luminance.
CONTRIBUTION_SHARE = 0.02
#: A light's shadow is "missing" when the image is shadowed at less than this share of the region.
MISSING_SHARE = 0.5
#: Extra shadow is reported when it covers at least this share of the region's size (and a few pixels).
EXTRA_SHARE = 0.25
EXTRA_MIN_PIXELS = 4
#: Extra shadow within this many pixels of the region's boundary is the boundary shifted, not a new shadow.
BOUNDARY_PIXELS = 3


def shadow_aovs(scene: m.Scene, aovs: dict[str, np.ndarray], geometry: str) -> dict[str, np.ndarray]:
    """``shadow.<k>`` (H, W) float32 per light k with shadows (1: blocked), and ``shadow_uncertain`` (H, W)."""
    from harness.imageio import aov
    from harness.shading.oracle import light_at
    from harness.shading.visibility import uncertain_visibility

    lights = [(k, light) for k, light in enumerate(scene.lights) if light.shadows]
    if not lights or "object_id" not in aovs:
        return {}
    ids = np.rint(np.asarray(aovs["object_id"])).astype(np.int64)
    covered = ids > 0
    p = aov(aovs, "position")[covered].astype(np.float64)
    n = aov(aovs, "normal")[covered].astype(np.float64)
    with np.errstate(invalid="ignore", divide="ignore"):
        n = n / np.linalg.norm(n, axis=-1, keepdims=True)
    visibility = uncertain_visibility(scene, geometry=geometry)
    out: dict[str, np.ndarray] = {}
    uncertain = np.zeros(ids.shape, dtype=bool)
    for k, light in lights:
        to_light, intensity, dist = light_at(light, p)
        reaches = (np.einsum("ij,ij->i", n, to_light) > 0) & (intensity.max(axis=-1) > 0)
        lit, certain = visibility.uncertain(light, p, to_light, dist, n)
        blocked = np.zeros(ids.shape, dtype=np.float32)
        blocked[covered] = (reaches & ~lit & certain).astype(np.float32)
        uncertain[covered] |= reaches & ~certain
        out[f"shadow.{k}"] = blocked
    out["shadow_uncertain"] = uncertain.astype(np.float32)
    return out


@dataclass
class ShadowFinding:
    """One light's shadow in the image against the reference's: pixel counts and what they mean."""

    light: int
    kind: str
    region: int
    shadowed_in_region: int
    extra: int
    extra_near_boundary: int
    problem: str | None

    def to_json(self) -> dict:
        return dataclasses.asdict(self)


def _without(scene: m.Scene, k: int, *, drop: bool) -> m.Scene:
    lights = list(scene.lights)
    if drop:
        del lights[k]
    else:
        lights[k] = dataclasses.replace(lights[k], shadows=False)
    return dataclasses.replace(scene, lights=tuple(lights))


def _near(mask: np.ndarray, pixels: int) -> np.ndarray:
    from scipy.ndimage import binary_dilation

    return binary_dilation(mask, iterations=pixels) if mask.any() else mask


def shadow_findings(image: np.ndarray, reference_aovs: dict[str, np.ndarray], scene: m.Scene, shading: str,
                    ours: np.ndarray, transform=None) -> list[ShadowFinding]:
    """Per light with a shadow AOV: is the image shadowed where it should be, and only there?

    Where it should be is where our rasterizer's image ``ours`` of the same method is (flat and Gouraud shading
    place shadows per face and per vertex, Phong shading per pixel, as the reference does): the pixels the light
    matters at (:data:`CONTRIBUTION_SHARE`) where ``ours`` is closer to our render without the light than to the
    one with it unblocked. ``transform`` maps our renders to the image's display (clip, quantise).
    """
    from harness.metrics._core import luminance
    from harness.metrics.masks import shadow_lights
    from harness.raster import render

    def render_ours(s: m.Scene) -> np.ndarray:
        rgb = render(s, shading=shading).rgb.astype(np.float64)
        return luminance(transform(rgb) if transform is not None else rgb)

    image_y, ours_y = luminance(np.asarray(image, dtype=np.float64)), luminance(np.asarray(ours, dtype=np.float64))
    covered = np.rint(reference_aovs["object_id"]).astype(np.int64) > 0
    uncertain = reference_aovs.get("shadow_uncertain", np.zeros(covered.shape)) > 0
    peak = float(ours_y.max()) or 1.0
    findings = []
    for k in shadow_lights(reference_aovs):
        unblocked, without = render_ours(_without(scene, k, drop=False)), render_ours(_without(scene, k, drop=True))
        matters = covered & ~uncertain & (unblocked - without >= CONTRIBUTION_SHARE * peak)

        def shadowed(y: np.ndarray, matters=matters, unblocked=unblocked, without=without) -> np.ndarray:
            return matters & (np.abs(y - without) < np.abs(y - unblocked))

        region, found = shadowed(ours_y), shadowed(image_y)
        extra = found & ~_near(region, 1)
        extra_near = extra & _near(region, BOUNDARY_PIXELS)
        size, hit = int(region.sum()), int(found[region].sum())
        kind = scene.lights[k].type
        problem = None
        if size and hit < MISSING_SHARE * size:
            problem = (f"shadows missing (light {k}, {kind}): lit in {size - hit} of the {size} pixels its shadow "
                       f"covers")
        elif int(extra.sum()) >= max(EXTRA_MIN_PIXELS, EXTRA_SHARE * size):
            if size and extra_near.sum() >= 0.5 * extra.sum():
                problem = (f"shadow boundary shifted (light {k}, {kind}): {int(extra.sum())} pixels shadowed just "
                           f"outside its shadow of {size} pixels")
            else:
                problem = (f"shadows where the reference has none (light {k}, {kind}): {int(extra.sum())} pixels "
                           f"shadowed that the light reaches")
        findings.append(ShadowFinding(k, kind, size, hit, int(extra.sum()), int(extra_near.sum()), problem))
    return findings
