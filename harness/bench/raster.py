"""``harness bench raster``: rasterizer frame times on a tessellated sphere, beside a real OpenGL pipeline
(:mod:`harness.bench.opengl`: Mesa's llvmpipe through EGL, the same triangles and shading) measured in the
same run, frame for frame, and beside Mitsuba's render of the same mesh (numba uses ``NUMBA_NUM_THREADS``
threads, llvmpipe ``LP_NUM_THREADS``; both default to one per core)."""

from __future__ import annotations

import math
import statistics
import time

from harness.bench import opengl
from harness.errors import ParameterError
from harness.raster.render import compile, render
from harness.scene import loads
from harness.vocabulary import SHADINGS

_SCENE = """
[camera]
origin = [0.0, 0.0, 3.2]
target = [0.0, 0.0, 0.0]
fov = {fov!r}
width = {width}
height = {height}
[ambient]
intensity = 0.1
[materials.m]
ka = 1.0
kd = 0.7
ks = 0.5
n = 30.0
[[objects]]
shape = "sphere"
material = "m"
radius = 1.0
tessellation = {segments}
[[lights]]
type = "point"
position = [-3.0, 4.0, 5.0]
intensity = 40.0
attenuation = [0.0, 0.0, 1.0]
"""


def sphere_segments(triangles: int) -> int:
    """Segments of the UV sphere with about ``triangles`` triangles (segments²: s around, s/2 rings, 2 each)."""
    return max(4, round(math.sqrt(triangles)))


#: The vertical field of view of a landscape image (and the horizontal one of a square or portrait image).
FIELD_OF_VIEW = 45.0
#: What one of our timed frames does (OpenGL's: :data:`harness.bench.opengl.FRAME`).
FRAME = ("render(scene, shading, aovs=()): project, clip, rasterize and shade the cached triangulation into a new "
         "(H, W, 3) float32 colour image")
#: Untimed frames of each renderer before the timed ones (numba's cache is loaded by compile(); these warm
#: the triangulation cache, llvmpipe's shader JIT and both renderers' buffers).
WARMUP = 2


def image_size(size) -> tuple[int, int]:
    """(width, height) of ``size``: a side (a square image) or a (width, height) pair.

    Raises
    ------
    harness.errors.ParameterError
        Naming ``size`` unless it is a positive integer or a pair of them.
    """
    pair = (size, size) if isinstance(size, int) else tuple(size)
    if len(pair) != 2 or not all(isinstance(v, int) and not isinstance(v, bool) and v >= 1 for v in pair):
        raise ParameterError("size", f"expected a side or (width, height) of positive integers, got {size!r}")
    return pair


def bench_scene(triangles: int, size):
    """The benchmark's scene: a specular sphere of about ``triangles`` triangles, one point light, no shadows.

    ``size`` is the image's side or (width, height). The sphere fills the same share of the image's shorter
    side whatever the aspect: the field of view along the shorter side is :data:`FIELD_OF_VIEW` (the camera's
    ``fov`` is along the width, so a landscape image widens it).
    """
    width, height = image_size(size)
    half = math.radians(FIELD_OF_VIEW) / 2
    fov = math.degrees(2 * math.atan(math.tan(half) * max(1.0, width / height)))
    return loads(_SCENE.format(width=width, height=height, fov=fov, segments=sphere_segments(triangles)))


def _median_ms(times: list[float]) -> float:
    return 1000 * statistics.median(times)


def bench_case(triangles: int, size, shading: str, repeats: int = 5, *, gl=True) -> dict:
    """Median frame time of a Phong/Gouraud/flat-shaded sphere of about ``triangles`` triangles, beside the
    OpenGL baseline's.

    ``size`` is the image's side or (width, height). ``gl``: True measures the OpenGL baseline
    (:mod:`harness.bench.opengl`) in the same run, False skips it, an open
    :class:`harness.bench.opengl.GLPipeline` of this case's scene (:func:`bench_scene`) is used as it is.
    After :data:`WARMUP` untimed frames of each, the two renderers' timed frames alternate (ours, then
    OpenGL's, ``repeats`` times), so that a change in the machine's load falls on both alike. Each side's frame
    makes the RGB float image in memory and nothing else: ours is :data:`FRAME` (no AOVs), OpenGL's
    :data:`harness.bench.opengl.FRAME` (the mesh uploaded and the program compiled before).

    Returns dict(triangles (actual count), width, height, shading, ms_per_frame (median of ``repeats``),
    ms_min, triangles_per_s, compile_s (time of :func:`harness.raster.compile`: compilation, or loading
    numba's cache), repeats, frame (:data:`FRAME`), gl_ms (OpenGL's median frame), gl_ms_min, gl_ratio
    (ours / OpenGL), gl_frame (:data:`harness.bench.opengl.FRAME`), gl_draw_calls (per frame),
    gl_renderer (``GL_RENDERER``), gl_unavailable (why there is no OpenGL figure: a reason such as
    "not installed: …", "skipped" for ``gl=False``; None when measured)). gl_ms, gl_ms_min, gl_ratio,
    gl_frame, gl_draw_calls and gl_renderer are None where OpenGL was not measured.
    """
    if repeats < 1:
        raise ParameterError("repeats", f"must be >= 1, got {repeats}")
    compile_s = compile()
    scene = bench_scene(triangles, size)
    width, height = image_size(size)
    n_faces = len(scene.objects[0].triangulate().faces)
    pipeline, reason, own = None, "skipped", False
    if gl is True:
        pipeline, reason = opengl.open_pipeline(scene, shadings=(shading,))
        own = pipeline is not None
    elif gl is not False:
        pipeline, reason = gl, None
        if (pipeline.width, pipeline.height, pipeline.triangles) != (width, height, n_faces):
            raise ParameterError("gl", f"the pipeline holds {pipeline.triangles} triangles at "
                                       f"{pipeline.width}x{pipeline.height}, not this case's scene")
    try:
        times, gl_times = _alternate(scene, shading, repeats, pipeline)
        draw_calls = pipeline.draw_calls(shading) if pipeline is not None else None
    finally:
        if own:
            pipeline.close()
    ms = _median_ms(times)
    gl_ms = _median_ms(gl_times) if gl_times else None
    measured = pipeline is not None
    return dict(triangles=n_faces, width=width, height=height, shading=shading, ms_per_frame=ms,
                ms_min=1000 * min(times), triangles_per_s=n_faces / (ms / 1000), compile_s=compile_s,
                repeats=repeats, frame=FRAME, gl_ms=gl_ms, gl_ms_min=1000 * min(gl_times) if gl_times else None,
                gl_ratio=ms / gl_ms if gl_ms else None, gl_frame=opengl.FRAME if measured else None,
                gl_draw_calls=draw_calls,
                gl_renderer=pipeline.renderer if measured else None,
                gl_unavailable=None if measured else reason)


def _alternate(scene, shading: str, repeats: int, pipeline) -> tuple[list[float], list[float]]:
    """Warm-up frames, then ``repeats`` timed frames of ours and of ``pipeline`` (if any), alternating."""
    for _ in range(WARMUP):
        render(scene, shading=shading, aovs=())  # triangulation is cached after this
        if pipeline is not None:
            pipeline.frame(shading)  # compiles and uploads on the first call
    times, gl_times = [], []
    for _ in range(repeats):
        start = time.perf_counter()
        render(scene, shading=shading, aovs=())
        times.append(time.perf_counter() - start)
        if pipeline is not None:
            start = time.perf_counter()
            pipeline.frame(shading)
            gl_times.append(time.perf_counter() - start)
    return times, gl_times


def bench_raster(triangles=(1_000, 10_000, 100_000, 1_000_000), sizes=(512, 1024),
                 shadings=SHADINGS, *, repeats: int = 5, mitsuba: bool = True,
                 gl: bool = True, variant: str = "auto") -> list[dict]:
    """Rasterizer frame times, each beside the OpenGL baseline's (:func:`bench_case`) and Mitsuba's render of
    the same mesh (``geometry="mesh"``).

    ``sizes``: image sides or (width, height) pairs. One record per (triangles, size, shading):
    :func:`bench_case`'s fields plus ``mitsuba_ms`` (median direct-mode render of the same scene, AOVs
    included, as a reference build pays) and ``ratio`` = raster / Mitsuba. One OpenGL pipeline per (triangles,
    size) draws every shading (the mesh uploaded once, outside the timing).
    """
    sizes = [image_size(size) for size in sizes]
    records = []
    for n in triangles:
        for size in sizes:
            scene = bench_scene(n, size)
            mitsuba_ms = _mitsuba_ms(scene, repeats, variant) if mitsuba else None
            pipeline, reason = opengl.open_pipeline(scene, shadings=shadings) if gl else (None, "skipped")
            try:
                for shading in shadings:
                    rec = bench_case(n, size, shading, repeats, gl=pipeline if pipeline is not None else False)
                    if pipeline is None:
                        rec["gl_unavailable"] = reason
                    rec["mitsuba_ms"] = mitsuba_ms
                    rec["ratio"] = rec["ms_per_frame"] / mitsuba_ms if mitsuba_ms else None
                    records.append(rec)
            finally:
                if pipeline is not None:
                    pipeline.close()
    return records


def _mitsuba_ms(scene, repeats: int, variant: str) -> float:
    from harness.mitsuba.render import render_scene

    render_scene(scene, geometry="mesh", variant=variant)  # compiles
    return 1000 * statistics.median(render_scene(scene, geometry="mesh", variant=variant).render_s
                                    for _ in range(repeats))
