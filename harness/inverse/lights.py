"""Which light lit which image, and the light's direction and intensity at every pixel.

Photometric stereo needs, per image ``k``, the unit direction ``L_k`` from the surface to its light and the
intensity ``E_k = Ip·att`` arriving there. Three ways to say which light lit which image:

1. **One scene per image**, each with exactly one light (the files differ only in their light).
2. **One scene with exactly K lights** for K images: image ``k`` is lit by the scene's light ``k`` alone.
3. **One scene and K directions** ``to_light`` (from the surface towards the light): directional lights of
   the given ``irradiance``; the scene's own lights are ignored.

Directional lights are the same at every pixel. Point and spot lights depend on the surface position, so
they need a position map (the ``position`` AOV of a render: known geometry, "near-light" photometric
stereo); the intensity then includes the attenuation and the spot cone (:func:`harness.shading.oracle.light_at`).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from harness.scene import model as m
from harness.shading.oracle import light_at


def lights_for_images(scenes: Sequence[m.Scene], count: int, *, to_light=None,
                      irradiance: float = 1.0) -> list[m.Light]:
    """The light of each of ``count`` images (see the module docstring for the three ways).

    Parameters
    ----------
    scenes : sequence of Scene
        One scene, or one per image.
    count : int
        Number of images.
    to_light : array_like (count, 3), optional
        Directions from the surface towards each image's light (way 3; needs exactly one scene).
    irradiance : float
        Intensity of the lights of way 3.

    Raises
    ------
    ValueError
        Naming ``scenes`` or ``to_light`` when the counts do not match, a scene of way 1 has more or fewer
        than one light, or the scenes' cameras differ.
    """
    scenes = list(scenes)
    if not scenes:
        raise ValueError("scenes: give one scene, or one per image")
    cameras = {scene.camera for scene in scenes}
    if len(cameras) > 1:
        raise ValueError("scenes: the scenes' cameras differ; photometric stereo needs one camera for all images")
    if to_light is not None:
        if len(scenes) != 1:
            raise ValueError(f"to_light: give one scene with the directions, got {len(scenes)} scenes")
        directions = np.asarray(to_light, dtype=np.float64)
        if directions.shape != (count, 3):
            raise ValueError(f"to_light: expected {count} directions (one per image) as ({count}, 3), got shape "
                             f"{directions.shape}")
        if not (np.isfinite(irradiance) and irradiance > 0):
            raise ValueError(f"irradiance: must be a finite number > 0, got {irradiance}")
        return [m.DirectionalLight(intensity=(float(irradiance),) * 3, shadows=False,
                                   direction=tuple(float(c) for c in -d)) for d in directions]
    if len(scenes) == 1:
        lights = scenes[0].lights
        if len(lights) != count:
            raise ValueError(f"scenes: the scene {scenes[0].file} has {len(lights)} lights for {count} images; give "
                             "one light per image (image k lit by light k), one scene per image, or to_light")
        return list(lights)
    if len(scenes) != count:
        raise ValueError(f"scenes: {len(scenes)} scenes for {count} images; give one scene per image, or one scene")
    for scene in scenes:
        if len(scene.lights) != 1:
            raise ValueError(f"scenes: {scene.file} has {len(scene.lights)} lights; with one scene per image each "
                             "scene must have exactly one light")
    return [scene.lights[0] for scene in scenes]


def needs_positions(lights: Sequence[m.Light]) -> bool:
    """Whether any light depends on the surface position (point and spot lights do)."""
    return any(not isinstance(light, m.DirectionalLight) for light in lights)


def light_field(lights: Sequence[m.Light], shape: tuple[int, int], positions=None):
    """Per-pixel unit direction to each light and the intensity arriving there.

    Parameters
    ----------
    lights : sequence of Light
        One light per image.
    shape : (int, int)
        Image ``(H, W)``.
    positions : array_like (H, W, 3), optional
        World-space surface position per pixel; required when a light is a point or spot light.

    Returns
    -------
    to_light : ndarray (K, H, W, 3)
        Unit directions from the surface to the lights (zero where a point light coincides with the point).
    irradiance : ndarray (K, H, W, 3)
        ``Ip·att`` (and the spot cone) per channel.

    Raises
    ------
    ValueError
        When ``positions`` is missing but needed, or has the wrong shape.
    """
    if positions is None:
        if needs_positions(lights):
            raise ValueError("positions: point and spot lights need the surface position of every pixel (the "
                             "'position' AOV of a render); give it or use directional lights")
        positions = np.zeros((*shape, 3))
    positions = np.asarray(positions, dtype=np.float64)
    if positions.shape != (*shape, 3):
        raise ValueError(f"positions: expected shape ({shape[0]}, {shape[1]}, 3), got {positions.shape}")
    points = positions.reshape(-1, 3)
    directions, intensities = [], []
    for light in lights:
        to_light, intensity, _ = light_at(light, points)
        directions.append(np.nan_to_num(to_light).reshape(*shape, 3))
        intensities.append(intensity.reshape(*shape, 3))
    return np.stack(directions), np.stack(intensities)
