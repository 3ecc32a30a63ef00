"""The rasterization pipeline: triangles in, shaded pixels out. It knows nothing about lighting.

Its stages, each a module of numba kernels over all vertices, triangles, tiles or pixel rows (no Python loop
per item; parallel over chunks of triangles, tiles and rows):

1. :mod:`~harness.raster.clip`: vertex transform to clip space, clipping against the near and far planes
   and a guard band, projection to the screen;
2. :mod:`~harness.raster.scan`: binning into screen tiles and watertight scan conversion (top-left fill rule,
   a z-buffer on 1/W) into a visibility buffer, the winning triangle per sample;
3. :mod:`~harness.raster.resolve`: deferred shading of the visible samples by the shader's fragment stage
   (:func:`harness.raster.shaders.fragment`, opaque to the pipeline), box-filtered to pixels, with the AOVs.

This module runs them in order. What a shader's fragment stage reads and writes is its own declaration
(:class:`harness.raster.shaders.FragmentNeeds`); the pipeline only adds what the AOVs asked for need.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from harness import threads
from harness.raster.clip import RasterTriangles, clip_triangles, transform_vertices
from harness.raster.layout import W_COVERAGE, W_DEPTH, W_NORMAL, W_OBJECT, W_POSITION, W_TERMS, WANT_FIELDS
from harness.raster.resolve import centre_order, colour_scratch, resolve_colours, resolve_samples, sample_scratch
from harness.raster.scan import Visibility, rasterize
from harness.raster.shaders import ShaderProgram
from harness.vocabulary import RASTER_AOVS, TERMS

#: The fewest pixels per chunk of the fragment stage (:func:`harness.threads.run`): whole rows of them.
_GRAIN_PIXELS = 4096


def scan_convert(p_world: np.ndarray, faces: np.ndarray, world_to_clip: np.ndarray, width: int, height: int,
                 ssaa: int, lap: Callable[[str], None]) -> tuple[RasterTriangles, Visibility]:
    """The geometry stages: transform, clip and scan-convert ``faces`` on the (height·K, width·K) sample grid.

    ``lap(stage)`` is called after each stage (``transform``, ``clip``, ``raster``), for the frame's timings.
    """
    p_clip = transform_vertices(p_world, world_to_clip)
    lap("transform")
    raster = clip_triangles(p_clip, faces, width, height)
    lap("clip")
    visibility = rasterize(raster, width, height, ssaa)
    lap("raster")
    return raster, visibility


def shade_pixels(visibility: Visibility, raster: RasterTriangles, faces: np.ndarray, p_world: np.ndarray,
                 face_object: np.ndarray, program: ShaderProgram, *, interp: str = "screen",
                 aovs=RASTER_AOVS) -> dict[str, np.ndarray]:
    """Deferred shading of every visible sample, box-filtered to pixels, with the per-pixel AOVs ``aovs``.

    Per covered sample: barycentric weights in its original face (float64; "screen": linear in screen
    space, "perspective": perspective-correct), the perspective-correct world position, the shader's
    vertex varyings interpolated with those weights (in the varyings' dtype) and its face varyings; the
    shader (:func:`harness.raster.shaders.fragment`) returns the colour, the ambient, diffuse and specular
    terms and the shading normal. They are averaged over the K × K samples (uncovered ones count as 0). What
    no output needs is not computed: the terms only for their AOVs, the weights only where the shader
    interpolates (:class:`~harness.raster.shaders.FragmentNeeds`) or for ``depth`` and ``position``, the
    position only where the shader reads it and for its AOV, the perspective-correct weights only for
    perspective interpolation, the position and the depth; the colour is the same bits whichever AOVs are
    asked for.

    The AOVs ``depth``, ``position``, ``normal`` and ``object_id`` come from the pixel's representative
    sample: the most frequent label (object index + 1, background 0) among its K × K samples, ties to
    the label met first in order of distance to the pixel centre, and of that label the sample nearest
    the centre; 0 where that label is the background. Returns float32 (H, W[, 3]) arrays: ``rgb`` and each
    of ``aovs`` (:data:`harness.vocabulary.RASTER_AOVS`).
    """
    height, width = visibility.raster_id.shape[0] // visibility.ssaa, visibility.raster_id.shape[1] // visibility.ssaa
    wanted = set(aovs)
    terms = bool(wanted & set(TERMS))
    needs = program.needs
    if needs.baked and (terms != program.terms or ("normal" in wanted) != program.normals):
        raise ValueError("program: its varyings were built for other AOVs than asked for")
    none3, none1 = np.zeros((1, 1, 3), np.float32), np.zeros((1, 1), np.float32)

    def image(name: str, channels: int) -> np.ndarray:
        if name == "rgb" or name in wanted or (name in TERMS and terms):
            return np.zeros((height, width, 3) if channels == 3 else (height, width), np.float32)
        return none3 if channels == 3 else none1

    out = {name: image(name, 3) for name in ("rgb", *TERMS, "position", "normal")}
    out.update({name: image(name, 1) for name in ("depth", "object_id", "coverage")})
    wants = np.zeros(WANT_FIELDS, np.bool_)
    wants[W_TERMS] = terms
    for field, name in ((W_NORMAL, "normal"), (W_DEPTH, "depth"), (W_POSITION, "position"), (W_OBJECT, "object_id"),
                        (W_COVERAGE, "coverage")):
        wants[field] = name in wanted
    varyings = (program.vertex_varyings, program.face_varyings)
    perspective = interp == "perspective"
    if len(raster) and needs.baked and not wanted:
        threads.run(resolve_colours, height, visibility.raster_id, raster.arrays(), faces, varyings, visibility.ssaa,
                    perspective, needs.weights, out["rgb"], grain=_GRAIN_PIXELS // width,
                    scratch=functools.partial(colour_scratch, program.vertex_varyings.dtype))
    elif len(raster):
        threads.run(resolve_samples, height, visibility.raster_id, raster.arrays(), (faces, p_world, face_object),
                    varyings, program.shader, program.uniforms, (needs.weights, needs.position),
                    wants, visibility.ssaa, perspective, centre_order(visibility.ssaa),
                    tuple(out[name] for name in ("rgb", *RASTER_AOVS)), grain=_GRAIN_PIXELS // width,
                    scratch=functools.partial(sample_scratch, program.vertex_varyings.dtype,
                                              program.vertex_varyings.shape[1], visibility.ssaa))
    return {name: image for name, image in out.items() if name == "rgb" or name in wanted}


@dataclass(frozen=True)
class PixelFragments:
    """What the visibility buffer holds at each covered pixel centre (one sample per pixel), for shading it
    another way than the rasterizer's shaders do (validate's candidate pipelines).

    ``pixels`` (P,) flat indices of the covered pixels (row-major), ``face`` (P,) the original face seen there,
    ``screen`` and ``perspective`` (P, 3) its barycentric weights in that face (linear in screen space, and
    perspective-correct), ``position`` (P, 3) the perspective-correct world position.
    """

    shape: tuple[int, int]
    pixels: np.ndarray
    face: np.ndarray
    screen: np.ndarray
    perspective: np.ndarray
    position: np.ndarray


def pixel_fragments(p_world: np.ndarray, faces: np.ndarray, world_to_clip: np.ndarray, width: int,
                    height: int) -> PixelFragments:
    """The geometry stages at one sample per pixel, and each covered pixel's face and weights in it.

    The weights are those of the fragment stage (:func:`harness.raster.resolve._face_weights`) in float64
    NumPy: edge functions at the pixel centre, 1/W for perspective, the clipped pieces' barycentrics mapped
    back to the face.
    """
    raster, visibility = scan_convert(p_world, faces, world_to_clip, width, height, 1, lambda _stage: None)
    rid = visibility.raster_id.reshape(-1)
    pixels = np.flatnonzero(rid >= 0)
    r = rid[pixels]
    x = (pixels % width + 0.5)[:, None]
    y = (pixels // width + 0.5)[:, None]
    xy = raster.p_screen[r]  # (P, 3, 2)
    ax, ay = xy[:, :, 0], xy[:, :, 1]
    # λ_i ∝ the area of the sub-triangle opposite vertex i: (p, v_{i+1}, v_{i+2}).
    bx, by = np.roll(ax, -1, axis=1), np.roll(ay, -1, axis=1)
    cx, cy = np.roll(ax, -2, axis=1), np.roll(ay, -2, axis=1)
    areas = (bx - x) * (cy - y) - (cx - x) * (by - y)
    screen = areas / areas.sum(axis=1, keepdims=True)
    weighted = screen * raster.inv_w[r]
    perspective = weighted / weighted.sum(axis=1, keepdims=True)
    clipped = raster.bary_index[r] >= 0
    if clipped.any():  # a clipped piece's vertices are points of the face: to barycentrics in the face
        pieces = raster.bary[raster.bary_index[r[clipped]]]  # (C, 3 vertices, 3 weights)
        screen[clipped] = np.einsum("cv,cvw->cw", screen[clipped], pieces)
        perspective[clipped] = np.einsum("cv,cvw->cw", perspective[clipped], pieces)
    face = raster.face[r]
    position = np.einsum("pv,pvk->pk", perspective, p_world[faces[face]])
    return PixelFragments((height, width), pixels, face, screen, perspective, position)
