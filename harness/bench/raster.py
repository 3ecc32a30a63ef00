"""``harness bench raster``: rasterizer frame times on a tessellated sphere, beside Mitsuba's render of the
same mesh (numba uses ``NUMBA_NUM_THREADS`` threads, one per core)."""

from __future__ import annotations

import math
import statistics
import time

from harness.raster.render import compile, render
from harness.scene import loads

_SCENE = """
[camera]
origin = [0.0, 0.0, 3.2]
target = [0.0, 0.0, 0.0]
fov = 45.0
width = {size}
height = {size}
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


def bench_scene(triangles: int, size: int):
    """The benchmark's scene: a specular sphere of about ``triangles`` triangles filling a size² image."""
    return loads(_SCENE.format(size=size, segments=sphere_segments(triangles)))


def bench_case(triangles: int, size: int, shading: str, repeats: int = 5) -> dict:
    """Median frame time of a Phong/Gouraud/flat-shaded sphere of about ``triangles`` triangles.

    Returns dict(triangles (actual count), width, height, shading, ms_per_frame (median of ``repeats``),
    compile_s (time of :func:`harness.raster.compile`: compilation, or loading numba's cache)).
    """
    compile_s = compile()
    scene = bench_scene(triangles, size)
    n_faces = len(scene.objects[0].triangulate().faces)
    render(scene, shading=shading)  # triangulation is cached after this
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        render(scene, shading=shading)
        times.append(time.perf_counter() - start)
    ms = 1000 * statistics.median(times)
    return dict(triangles=n_faces, width=size, height=size, shading=shading, ms_per_frame=ms,
                ms_min=1000 * min(times), triangles_per_s=n_faces / (ms / 1000), compile_s=compile_s,
                repeats=repeats)


def bench_raster(triangles=(1_000, 10_000, 100_000, 1_000_000), sizes=(512, 1024),
                 shadings=("flat", "gouraud", "phong"), *, repeats: int = 5, mitsuba: bool = True,
                 variant: str = "auto") -> list[dict]:
    """Rasterizer frame times, each beside Mitsuba's render of the same mesh (``geometry="mesh"``).

    One record per (triangles, size, shading): :func:`bench_case`'s fields plus
    ``mitsuba_ms`` (median phong-mode render of the same scene, AOVs included, as a reference build pays)
    and ``ratio`` = raster / Mitsuba.
    """
    records = []
    for n in triangles:
        for size in sizes:
            mitsuba_ms = _mitsuba_ms(bench_scene(n, size), repeats, variant) if mitsuba else None
            for shading in shadings:
                rec = bench_case(n, size, shading, repeats)
                rec["mitsuba_ms"] = mitsuba_ms
                rec["ratio"] = rec["ms_per_frame"] / mitsuba_ms if mitsuba_ms else None
                records.append(rec)
    return records


def _mitsuba_ms(scene, repeats: int, variant: str) -> float:
    from harness.mitsuba.render import render_scene

    render_scene(scene, geometry="mesh", variant=variant)  # compiles
    return 1000 * statistics.median(render_scene(scene, geometry="mesh", variant=variant).render_s
                                    for _ in range(repeats))
