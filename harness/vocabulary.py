"""The harness's words, each defined once and in one order; every other module imports them from here.

The model's own words (shading methods, specular models, terms, integrator modes, masks, metrics) are
descriptors in :mod:`harness.registry`, re-exported here by name; this module adds the harness's other words.
Specular models are listed by :func:`harness.registry.specular_models` at the time of use (a model may be
registered after import).
"""

from __future__ import annotations

from harness.registry import (
    HIGHER_IS_BETTER,
    INTEGRATOR_MODES,
    INTERPOLATED_SHADINGS,
    INTERPOLATIONS,
    MASK_NAMES,
    REPORT_MASKS,
    SHADINGS,
    SWEEP_MASKS,
    TERMS,
    specular_models,
)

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
RASTER_AOVS = (*TERMS, "depth", "position", "normal", "object_id", "coverage")
#: The render plans :func:`harness.plan.resolve_plan` knows by name.
PLAN_NAMES = ("minimal", "full")

__all__ = ["BACKENDS", "ENERGY_POLICIES", "GEOMETRIES", "HIGHER_IS_BETTER", "IMAGE_FORMATS", "INTERPOLATED_SHADINGS",
           "INTERPOLATIONS", "MASK_NAMES", "MESH_FORMATS", "MODES", "PLAN_NAMES", "PRECISIONS", "RASTER_AOVS",
           "REPORT_MASKS", "SHADINGS", "SWEEP_MASKS", "TERMS", "specular_models"]
