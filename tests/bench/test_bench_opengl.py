"""The OpenGL baseline of ``harness bench raster`` (:mod:`harness.bench.opengl`) draws the rasterizer's image.
No timing is asserted here (timings are noisy): structure and correctness only.

Tolerance of the image comparison (:data:`TOLERANCE`, relative to max(1, |ours|) per pixel): both renderers
evaluate the same model in float32, unit roundoff u = 2⁻²⁴ ≈ 6e-8, from the same float32 vertex data, but
along different paths: GLSL's normalize/exp/log against numba's, float32 plane equations for the varyings
against our float64 barycentrics. Each of the roughly 16 rounded steps that lead to cos α (normalising N, L
and V, the dot products, the gap |R − V|²/2) adds about u of relative error, and cosⁿα turns a relative error
δ of cos α into n·δ (d(cosⁿ)/cosⁿ = n·dcos/cos), the diffuse and ambient terms adding the 1: so 16·(n + 1)·u,
with the bench scene's n = 30, is 3e-5. (Measured on llvmpipe: the 99th percentile is below 1e-6.)

Rasterization rules differ where a pixel centre lies within llvmpipe's fixed-point grid (1/256 px) of a
triangle edge: there GL may take the other triangle. For Gouraud and Phong the two values nearly agree (the
varyings are continuous across edges; measured up to 1e-4 at one such pixel of 1820); for flat shading it is
the neighbouring face's colour, a whole step between faces. So the assertions are on the 99th percentile of
the compared pixels (the arithmetic) and on the share of pixels beyond the tolerance (at most :data:`TIES`,
the edge ties), not on the maximum. Only pixels whose 3×3 neighbourhood is covered in both images are
compared (the silhouettes' coverage differs by the same rules).
"""

from __future__ import annotations

import dataclasses
import sys

import numpy as np
import pytest
from environment_support import require_egl

from harness.bench import opengl
from harness.bench.raster import bench_scene
from harness.errors import ParameterError
from harness.raster import render
from harness.raster.render import SceneGeometry
from harness.scene import model as m
from harness.scene.catalog import resolve_scene, with_size

#: The bench scene, small: 64² and about 4 000 triangles (a frame of each renderer takes milliseconds).
SIZE = 64
TRIANGLES = 4_000
#: The bench scene's specular exponent (its ``_SCENE``), for the tolerance below.
SHININESS = 30.0
#: 16·(n + 1)·2⁻²⁴ (the module docstring derives it).
TOLERANCE = 16 * (SHININESS + 1) * 2.0**-24
#: The share of compared pixels allowed beyond TOLERANCE: pixel centres on a triangle edge (module docstring).
TIES = 0.01


@pytest.fixture(scope="module")
def egl():
    require_egl()


def interior(mask: np.ndarray) -> np.ndarray:
    """Pixels whose 3×3 neighbourhood lies in ``mask`` (outside the image counts as outside the mask)."""
    h, w = mask.shape
    padded = np.pad(mask, 1)
    return np.all([padded[1 + dy:1 + dy + h, 1 + dx:1 + dx + w] for dy in (-1, 0, 1) for dx in (-1, 0, 1)],
                  axis=0)


def relative_errors(image: np.ndarray, ours) -> np.ndarray:
    """Per-pixel relative error of ``image`` against our render, on the pixels covered (3×3) in both."""
    compared = interior((image > 0).any(axis=-1)) & interior(ours.aovs["object_id"] > 0)
    assert compared.sum() > 0.5 * (ours.aovs["object_id"] > 0).sum()
    error = np.abs(image - ours.rgb).max(axis=-1) / np.maximum(1.0, np.abs(ours.rgb).max(axis=-1))
    return error[compared]


def assert_same_shading(image: np.ndarray, ours) -> None:
    assert image.shape == ours.rgb.shape and image.dtype == np.float32
    assert np.isfinite(image).all()
    error = relative_errors(image, ours)
    assert np.percentile(error, 99) <= TOLERANCE, f"99th percentile {np.percentile(error, 99):.3g}"
    assert (~(error <= TOLERANCE)).mean() <= TIES, f"{(~(error <= TOLERANCE)).sum()} of {error.size} pixels off"


def without_shadows(scene: m.Scene) -> m.Scene:
    return dataclasses.replace(scene, lights=tuple(dataclasses.replace(light, shadows=False)
                                                   for light in scene.lights))


@pytest.fixture(scope="module")
def pipelines(egl):
    """An open pipeline of the small bench scene per interpolation (closed after the module)."""
    scene = bench_scene(TRIANGLES, SIZE)
    opened = {}
    for interp in opengl.INTERPOLATIONS:
        pipeline, reason = opengl.open_pipeline(scene, interp=interp)
        assert pipeline is not None, reason
        opened[interp] = pipeline
    yield scene, opened
    for pipeline in opened.values():
        pipeline.close()


@pytest.mark.parametrize("interp", ["screen", "perspective"])
@pytest.mark.parametrize("shading", ["flat", "gouraud", "phong"])
def test_the_gl_image_is_our_rasterizers(pipelines, shading, interp):
    scene, opened = pipelines
    assert_same_shading(opened[interp].render(shading), render(scene, shading=shading, interp=interp))


@pytest.mark.parametrize(("gl_shading", "our_shading"), [("flat", "gouraud"), ("gouraud", "phong"),
                                                         ("phong", "gouraud")])
def test_the_comparison_tells_the_shadings_apart(pipelines, gl_shading, our_shading):
    scene, opened = pipelines
    error = relative_errors(opened["screen"].render(gl_shading), render(scene, shading=our_shading))
    assert (error > TOLERANCE).mean() > 10 * TIES


@pytest.mark.parametrize("name", ["spot_floor", "directional_scene", "teapot"])
def test_spot_and_directional_lights_and_several_materials(egl, name):
    scene = without_shadows(with_size(resolve_scene(name), (64, 48)))
    for shading in opengl.SHADINGS:
        image, reason = opengl.render_image(scene, shading)
        assert reason is None
        ours = render(scene, shading=shading)
        # Tolerance with the largest exponent of the scene's materials (the derivation's n).
        n = max(scene.materials[obj.material].n for obj in scene.objects)
        error = relative_errors(image, ours)
        limit = 16 * (n + 1) * 2.0**-24
        assert np.percentile(error, 99) <= limit and (~(error <= limit)).mean() <= TIES, (shading, error.max())


def test_lights_of_every_kind_together_and_no_light_at_all(egl):
    """The shaders are written for the scene's lights, one call per light: several of mixed kinds (and a
    Blinn-Phong material) and none at all draw our image."""
    base = without_shadows(with_size(resolve_scene("spot_floor"), (64, 48)))
    point = m.PointLight(intensity=(20.0, 20.0, 20.0), shadows=False, position=(-2.0, 3.0, 4.0),
                         attenuation=(0.0, 0.0, 1.0))
    sun = m.DirectionalLight(intensity=(0.5, 0.5, 0.5), shadows=False, direction=(0.3, -1.0, -0.2))
    blinn = {name: dataclasses.replace(material, model="blinn-phong") for name, material in base.materials.items()}
    for scene in (dataclasses.replace(base, lights=(*base.lights, point, sun, *base.lights), materials=blinn),
                  dataclasses.replace(base, lights=())):
        n = max(scene.materials[obj.material].n for obj in scene.objects)
        limit = 16 * (n + 1) * 2.0**-24
        for shading in opengl.SHADINGS:
            image, reason = opengl.render_image(scene, shading)
            assert reason is None
            error = relative_errors(image, render(scene, shading=shading))
            assert np.percentile(error, 99) <= limit and (~(error <= limit)).mean() <= TIES, (shading, error.max())


def test_flat_faces_share_vertices_and_own_their_provoking_vertex():
    """Flat shading draws indexed vertices: each face's last corner (OpenGL's provoking vertex) is its own and
    carries its centroid and normal, its corners keep their positions and winding, and a UV sphere needs about
    one vertex per face (not three)."""
    geometry = SceneGeometry.from_scene(bench_scene(TRIANGLES, SIZE))
    vertices, indices = opengl.flat_layout(geometry)
    assert indices.dtype == np.int32 and indices.shape == geometry.faces.shape
    provoking = indices[:, 2]
    assert len(np.unique(provoking)) == len(indices)
    per_face = np.hstack([geometry.centroid, geometry.face_normal]).astype("f4")
    assert np.array_equal(vertices[provoking, 3:], per_face)
    corners = vertices[indices, :3]
    rotations = [geometry.p_world[np.roll(geometry.faces, -r, axis=1)].astype("f4") for r in range(3)]
    assert np.any([np.all(corners == rotation, axis=(1, 2)) for rotation in rotations], axis=0).all()
    assert len(vertices) <= 1.02 * len(indices)


def test_the_renderer_string_and_the_frame_are_reported(pipelines):
    scene, opened = pipelines
    pipeline = opened["screen"]
    assert pipeline.renderer == opengl.renderer() and pipeline.renderer  # e.g. "llvmpipe (LLVM 15.0.6, 256 bits)"
    assert opengl.unavailable() is None
    timing = pipeline.time("phong", repeats=2, warmup=1)
    assert set(timing) == {"ms", "ms_min", "repeats", "warmup", "renderer", "triangles"}
    assert timing["ms"] >= timing["ms_min"] > 0 and timing["repeats"] == 2
    assert timing["triangles"] == pipeline.triangles == len(scene.objects[0].triangulate().faces)
    assert (pipeline.width, pipeline.height) == (SIZE, SIZE)


def test_shadows_and_bad_parameters_are_refused_before_a_context_is_made(monkeypatch):
    monkeypatch.setattr(opengl, "_create_context", lambda: pytest.fail("a context was created"))
    shadowed = with_size(resolve_scene("directional_scene"), (16, 12))
    with pytest.raises(ParameterError, match=r"^scene: lights\[\d\] casts shadows"):
        opengl.open_pipeline(shadowed)
    with pytest.raises(ParameterError, match="^interp 'linear': must be one of screen, perspective"):
        opengl.open_pipeline(bench_scene(100, 16), interp="linear")
    with pytest.raises(ParameterError, match="^shading 'toon': must be one of flat, gouraud, phong"):
        opengl.time_frames(bench_scene(100, 16), ("toon",))


def test_a_missing_moderngl_is_a_reason_not_an_exception(monkeypatch):
    monkeypatch.setitem(sys.modules, "moderngl", None)  # import moderngl raises ImportError
    scene = bench_scene(100, 16)
    assert opengl.open_pipeline(scene) == (None, f"not installed ({opengl.INSTALL_HINT})")
    assert opengl.time_frames(scene) == (None, f"not installed ({opengl.INSTALL_HINT})")
    assert opengl.render_image(scene)[0] is None
