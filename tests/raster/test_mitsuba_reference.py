"""Phong-shaded rasterizer against the Mitsuba reference of the same triangles, pixel by pixel.

Mitsuba interpolates vertex normals with the hit point's barycentric coordinates, i.e. perspective-
correctly, so the rasterizer is compared with ``interp="perspective"``.

The two find each pixel's surface point and normal independently, so they agree to within how far those lie
apart (read off both renders' AOVs), as the error model propagates it: the oracle at the rasterizer's point is
in the model's interval at Mitsuba's point with that uncertainty, and the rasterizer's value within its own
interval's width of the oracle there. Mitsuba's own values are held to the oracle in tests/mitsuba.
"""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

from harness.mitsuba import render as render_module
from harness.raster import render
from harness.scene import loads
from harness.shading import error_model as E
from harness.shading.visibility import uncertain_visibility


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


SCENE_DIR = Path(__file__).resolve().parents[2] / "scenes"
SCENES = ["ambient_sphere", "blinn_sphere", "diffuse_sphere", "directional_scene", "example", "lowpoly_sphere",
          "mach_cylinder", "specular_sphere", "spot_floor", "teapot"]


#: Models written by the tests (tests/wavefront_models.py): an OBJ sphere whose faces switch between two MTL
#: materials mid-file, with the file's vertex normals and without (the seed's average), and an MTL texture
#: statement (reported, ignored).
OBJ_MODELS = {"obj_with_vn": True, "obj_without_vn": False}


def _obj_scene(name: str):
    import tempfile
    import warnings

    from wavefront_models import write_sphere_scene

    from harness.errors import HarnessWarning

    folder = Path(tempfile.mkdtemp(prefix=f"{name}-"))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HarnessWarning)
        return loads(write_sphere_scene(folder, normals=OBJ_MODELS[name]).read_text(), folder / "scene.toml")


@functools.cache
def pair(name: str):
    """(scene, Mitsuba's same-mesh render, ours perspective-correct, the silhouette band, |ours − Mitsuba|)."""
    scene = _obj_scene(name) if name in OBJ_MODELS else small(SCENE_DIR, name)
    ref = render_module.render_scene(scene, geometry="mesh")
    ours = render(scene, shading="phong", interp="perspective")
    band = silhouette_band(ref.aovs["object_id"]) | silhouette_band(ours.aovs["object_id"])
    return scene, ref, ours, band, np.abs(ours.rgb - ref.rgb).max(axis=-1)


@pytest.mark.parametrize("name", SCENES + list(OBJ_MODELS))
def test_phong_equals_mitsuba_off_the_silhouettes(name, record_property):
    scene, ref, ours, band, error = pair(name)
    peak = ref.rgb.max()
    record_property("silhouette_pixels", int(band.sum()))
    record_property("silhouette_max_error_of_peak", float(error[band].max() / peak))
    assert (ref.aovs["object_id"] > 0).mean() > 0.05
    np.testing.assert_array_equal(ours.aovs["object_id"][~band], ref.aovs["object_id"][~band])
    ids = np.rint(ref.aovs["object_id"]).astype(np.int64)
    inner = ~band & (ids > 0)
    p_ref, p_ours = ref.aovs["position"][inner].astype(np.float64), ours.aovs["position"][inner].astype(np.float64)
    apart = np.linalg.norm(p_ours - p_ref, axis=1)
    # Off the silhouettes both hit the same triangle at the same pixel centre, each in float32.
    assert (apart <= E.hit_point_error(p_ref, ref.aovs["normal"][inner], scene.camera.origin)).all()
    turned = np.linalg.norm(ours.aovs["normal"][inner].astype(np.float64) - ref.aovs["normal"][inner], axis=1)
    shadows = uncertain_visibility(scene, geometry="mesh")
    at_ref = E.term_bounds(scene, p_ref, ref.aovs["normal"][inner], ids[inner] - 1,
                           E.render_precision("raster", "float32"), position_error=apart, normal_error=turned,
                           visibility=shadows)
    own = E.term_bounds(scene, p_ours, ours.aovs["normal"][inner], ids[inner] - 1, E.render_precision("raster"),
                        visibility=shadows)
    values = np.stack([ours.aovs[t][inner] for t in ("ambient", "diffuse", "specular")], axis=1)
    outside = (values < at_ref.low - own.width) | (values > at_ref.high + own.width)
    assert not outside.any(), f"{outside.any(axis=(1, 2)).sum()} pixels differ beyond the error model"
    record_property("interior_max_error_of_peak", float(error[~band].max() / peak))


def test_the_readmes_raster_against_mitsuba_figure_is_the_largest_interior_difference():
    from readme_support import assert_near, stated_number

    largest = max(float(error[~band].max() / ref.rgb.max()) for _, ref, _, band, error in map(pair, SCENES))
    assert_near(stated_number(r"the largest difference off the silhouettes is ([\d.e-]+) of the peak"), largest)
