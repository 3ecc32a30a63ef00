"""The entry point: argument checks, the result's arrays, timings, warm-up and the benchmark."""

from __future__ import annotations

import numpy as np
import pytest

from harness.bench.raster import bench_case
from harness.raster import clip, compile, render
from harness.raster.camera import projection
from harness.raster.render import SceneGeometry

BALL = '[[objects]]\nshape = "sphere"\nmaterial = "m"\nradius = 1.0\ntessellation = 12\n' \
    '[[lights]]\ntype = "point"\nposition = [2.0, 2.0, 4.0]\nintensity = 10.0\n'


@pytest.mark.parametrize("kwargs, parameter", [
    (dict(shading="toon"), "shading"),
    (dict(interp="linear"), "interp"),
    (dict(ssaa=0), "ssaa"),
    (dict(ssaa=2.5), "ssaa"),
    (dict(dtype="float16"), "dtype"),
    (dict(dtype=int), "dtype"),
    (dict(meshes=[]), "meshes"),
    (dict(aovs=("albedo",)), "aovs"),
    (dict(aovs="depth"), "aovs"),
])
def test_bad_arguments_raise_value_error_naming_the_parameter(make_scene, kwargs, parameter):
    with pytest.raises(ValueError, match=f"^{parameter}: "):
        render(make_scene(BALL), **kwargs)


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_result_has_every_aov_as_float32_images(make_scene, shading):
    scene = make_scene(BALL, width=40, height=24)
    result = render(scene, shading=shading, ssaa=2)
    assert result.rgb.shape == (24, 40, 3) and result.rgb.dtype == np.float32
    three = {"position", "normal", "ambient", "diffuse", "specular"}
    assert set(result.aovs) == three | {"depth", "object_id", "coverage"}
    for name, image in result.aovs.items():
        assert image.dtype == np.float32
        assert image.shape == ((24, 40, 3) if name in three else (24, 40))
    np.testing.assert_allclose(result.rgb, result.aovs["ambient"] + result.aovs["diffuse"] + result.aovs["specular"],
                               rtol=1e-6)
    background = result.aovs["coverage"] == 0
    assert background.any() and (result.aovs["object_id"][background] == 0).all()
    assert (result.rgb[background] == 0).all() and (result.aovs["depth"][background] == 0).all()


SCENES_WITH_EVERYTHING = ("spot_floor", "directional_scene", "teapot", "blinn_sphere")
#: spot_floor with the near plane moved up to cut the floor in view: the clipped triangles' barycentric remap.
NEAR_CUT = "near_cut_floor"


@pytest.mark.parametrize("name", (*SCENES_WITH_EVERYTHING, NEAR_CUT))
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
@pytest.mark.parametrize(("interp", "ssaa", "dtype"), [("screen", 1, "float32"), ("perspective", 2, "float64")])
def test_rgb_is_bit_identical_with_and_without_aovs(scenes_dir, name, shading, interp, ssaa, dtype):
    from harness.scene import loads
    from harness.vocabulary import RASTER_AOVS

    path = scenes_dir / f"{'spot_floor' if name == NEAR_CUT else name}.toml"
    text = path.read_text().replace("width = 160", "width = 48").replace("height = 120", "height = 36")
    if name == NEAR_CUT:
        text = text.replace("[camera]\n", "[camera]\nnear = 5.0\n", 1)
    scene = loads(text, path)
    if name == NEAR_CUT:
        camera = scene.camera
        geometry = SceneGeometry.from_scene(scene)
        clipped = clip.clip_triangles(clip.transform_vertices(geometry.p_world, projection(camera).world_to_clip),
                                      geometry.faces, camera.width, camera.height)
        assert len(clipped.bary) > 0  # the case this scene is here for
    full = render(scene, shading=shading, interp=interp, ssaa=ssaa, dtype=dtype)
    assert set(full.aovs) == set(RASTER_AOVS)
    for aovs in [(), ("specular",), ("normal", "object_id"), ("depth", "coverage"), ("position",)]:
        some = render(scene, shading=shading, interp=interp, ssaa=ssaa, dtype=dtype, aovs=aovs)
        assert set(some.aovs) == set(aovs)
        np.testing.assert_array_equal(some.rgb, full.rgb)
        for name_ in aovs:  # an AOV asked for alone is the same as among all
            np.testing.assert_array_equal(some.aovs[name_], full.aovs[name_])


def test_timings_cover_the_stages_and_add_up_to_the_total(make_scene):
    timings = render(make_scene(BALL)).timings
    assert {"clip", "raster", "fragment_shading", "total"} <= set(timings)
    assert sum(v for k, v in timings.items() if k != "total") <= timings["total"] * (1 + 1e-9)


def _signature_counts() -> dict[str, int]:
    from numba.core.registry import CPUDispatcher

    from harness.raster import clip, resolve, scan, shaders, shadows

    return {f"{module.__name__}.{name}": len(obj.signatures) for module in (clip, scan, resolve, shaders, shadows)
            for name, obj in vars(module).items() if isinstance(obj, CPUDispatcher)}


def test_compile_leaves_nothing_for_render_to_compile(make_scene):
    assert compile() >= 0.0
    before = _signature_counts()
    scene = make_scene(BALL.replace("intensity = 10.0", "intensity = 10.0\nshadows = true"))
    for shading in ("phong", "gouraud", "flat"):
        for dtype in ("float32", "float64"):
            render(scene, shading=shading, dtype=dtype, interp="perspective", ssaa=3)
    assert _signature_counts() == before


def test_bench_case_reports_a_frame_time_for_about_the_requested_triangles():
    result = bench_case(2000, 64, "gouraud", repeats=2, gl=False)
    assert set(result) >= {"triangles", "width", "height", "shading", "ms_per_frame", "ms_min", "triangles_per_s",
                           "compile_s", "repeats"}
    assert result["triangles_per_s"] == pytest.approx(result["triangles"] / (result["ms_per_frame"] / 1000))
    assert 1500 <= result["triangles"] <= 2500
    assert result["width"] == result["height"] == 64 and result["ms_per_frame"] > 0
