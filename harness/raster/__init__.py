"""A software rasterizer with the seed's flat, Gouraud and Phong shading, framed exactly as Mitsuba.

>>> from harness.scene import load_scene
>>> from harness.raster import render
>>> result = render(load_scene("scenes/specular_sphere.toml"), shading="gouraud")  # doctest: +SKIP
>>> result.rgb.shape, sorted(result.aovs)  # doctest: +SKIP

Modules: :mod:`~harness.raster.camera` (Mitsuba's perspective sensor as matrices),
:mod:`~harness.raster.pipeline` (the stages in order: :mod:`~harness.raster.clip` transform and clip,
:mod:`~harness.raster.scan` bin and scan-convert, :mod:`~harness.raster.resolve` fragments and resolve),
:mod:`~harness.raster.shaders` (the model at vertices, faces or fragments),
:mod:`~harness.raster.layout` (the kernels' rows, field by field),
:mod:`~harness.raster.shadows` (shadow rays); timings live in
:mod:`harness.bench.raster`.
"""

from harness.raster.camera import Projection, projection, ray_directions, sample_offsets
from harness.raster.render import DTYPES, RasterResult, SceneGeometry, compile, render

__all__ = [
    "DTYPES", "Projection", "RasterResult", "SceneGeometry", "compile", "projection",
    "ray_directions", "render", "sample_offsets",
]
