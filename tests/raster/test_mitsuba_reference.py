"""Phong-shaded rasterizer against the Mitsuba reference of the same triangles, pixel by pixel.

Mitsuba interpolates vertex normals with the hit point's barycentric coordinates, i.e. perspective-
correctly, so the rasterizer is compared with ``interp="perspective"``.
"""

from __future__ import annotations

import numpy as np
import pytest

from harness.mitsuba import render as render_module
from harness.raster import render
from harness.scene import loads

#: Both render the same float32 model at the same points (the rasterizer's positions are exact in float64,
#: Mitsuba's in float32): measured max interior difference 5.2e-6 of the peak (teapot), 1.3e-6 elsewhere.
INTERIOR_OF_PEAK = 1e-4


def small(scenes_dir, name, width=64, height=48):
    text = (scenes_dir / f"{name}.toml").read_text()
    return loads(text.replace("width = 160", f"width = {width}").replace("height = 120", f"height = {height}"),
                 scenes_dir / f"{name}.toml")


def silhouette_band(object_id: np.ndarray) -> np.ndarray:
    """Pixels whose 3×3 neighbourhood holds a different object id (background included)."""
    padded = np.pad(object_id, 1, mode="edge")
    h, w = object_id.shape
    band = np.zeros(object_id.shape, bool)
    for dy in range(3):
        for dx in range(3):
            band |= padded[dy:dy + h, dx:dx + w] != object_id
    return band


SCENES = ["ambient_sphere", "diffuse_sphere", "directional_scene", "example", "lowpoly_sphere", "mach_cylinder",
          "specular_sphere", "spot_floor", "teapot"]


@pytest.mark.parametrize("name", SCENES)
def test_phong_equals_mitsuba_off_the_silhouettes(scenes_dir, name, record_property):
    scene = small(scenes_dir, name)
    ref = render_module.render_scene(scene, geometry="mesh")
    ours = render(scene, shading="phong", interp="perspective")
    band = silhouette_band(ref.aovs["object_id"]) | silhouette_band(ours.aovs["object_id"])
    peak = ref.rgb.max()
    error = np.abs(ours.rgb - ref.rgb).max(axis=-1)
    record_property("silhouette_pixels", int(band.sum()))
    record_property("silhouette_max_error_of_peak", float(error[band].max() / peak))
    assert (ref.aovs["object_id"] > 0).mean() > 0.05
    np.testing.assert_array_equal(ours.aovs["object_id"][~band], ref.aovs["object_id"][~band])
    assert error[~band].max() < INTERIOR_OF_PEAK * peak
