"""The harness's words, each defined once and in one order; every other module imports them from here.

The seed's model and the Mitsuba integrator share the terms and the integrator's modes, which the plugins
define (:mod:`plugins.common`, importable without Mitsuba).
"""

from __future__ import annotations

from plugins.common import INTEGRATOR_MODES, SPECULAR_MODELS, TERMS

#: How a rasterizer shades a polygon, in the seed's order: one value per polygon; the model at the vertices,
#: interpolated; the normals interpolated and the model at every pixel.
SHADINGS = ("flat", "gouraud", "phong")
#: How the rasterizer interpolates across a triangle: linearly in screen space (the seed's scanline
#: formulas) or perspective-correctly (linearly on the surface, as Mitsuba does).
INTERPOLATIONS = ("screen", "perspective")
#: The arithmetic the rasterizer computes in.
PRECISIONS = ("float32", "float64")
#: What Mitsuba renders: the exact analytic shapes (the truth) or the rasterizer's triangles.
GEOMETRIES = ("analytic", "mesh")
#: The two renderers of a scene: Mitsuba with our plugins (the reference) and our rasterizer.
BACKENDS = ("mitsuba", "raster")
#: Mitsuba's modes: the seed's local model, deterministic at each pixel centre, or path tracing.
MODES = INTEGRATOR_MODES
#: What path mode does with a material whose kd + ks > 1, which its normalized BSDF cannot render.
ENERGY_POLICIES = ("scale", "error")
#: Image files the harness reads and another renderer may write.
IMAGE_FORMATS = ("exr", "png", "npy")
#: Mesh files ``harness export`` writes.
MESH_FORMATS = ("obj", "ply", "json")
#: The rasterizer's outputs besides RGB, each computed only when asked for: the model's terms, the coverage
#: of the K × K samples, and the representative sample's object id, camera depth, position and normal.
RASTER_AOVS = ("ambient", "diffuse", "specular", "depth", "position", "normal", "object_id", "coverage")
#: The render plans :func:`harness.plan.resolve_plan` knows by name.
PLAN_NAMES = ("minimal", "full")

__all__ = ["BACKENDS", "ENERGY_POLICIES", "GEOMETRIES", "IMAGE_FORMATS", "INTERPOLATIONS", "MESH_FORMATS", "MODES",
           "PLAN_NAMES", "PRECISIONS", "RASTER_AOVS", "SHADINGS", "SPECULAR_MODELS", "TERMS"]
