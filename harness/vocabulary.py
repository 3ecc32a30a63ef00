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

# The defaults and choices below belong to the libraries named; they live here, in a module that imports no
# NumPy, because the command line's parser shows them (building it imports nothing heavy).
#: What :func:`harness.export.export_scene` writes: one of :data:`MESH_FORMATS`, or all of them.
EXPORT_FORMATS = (*MESH_FORMATS, "all")
#: :func:`harness.scene.importer.import_scene`'s view: from the front (+z), a little to the right and above,
#: looking at the model's centre; and its field of view along the width, in degrees.
IMPORT_VIEW = (-0.35, -0.35, -1.0)
IMPORT_FOV = 40.0
#: What :func:`harness.inverse.fit.fit_by_rendering` can fit, its optimizers (Adam on reverse-mode gradients,
#: Levenberg-Marquardt on forward-mode Jacobians) and their default iterations.
FIT_PARAMETERS = ("ka", "kd", "ks", "n", "normals")
FIT_METHODS = ("adam", "lm")
FIT_ITERATIONS = {"adam": 1000, "lm": 30}
#: :func:`harness.inverse.photometric.photometric_stereo`'s default bound on the light-direction condition
#: number: a noise σ (relative to ρE) becomes a normal error of up to about cond·σ radians, so 25 keeps 1 % noise
#: below ~15°.
PHOTOMETRIC_MAX_CONDITION = 25.0
#: :mod:`harness.validate`'s seconds per run of a renderer, and where references are cached when neither a cache
#: folder nor the environment variable ``HARNESS_CACHE`` says otherwise.
VALIDATE_TIMEOUT = 120.0
#: :mod:`harness.validate`'s default threshold, in multiples of the harness rasterizer's error (why:
#: :data:`harness.validate.judge.BASELINE_FACTOR`).
VALIDATE_BASELINE_FACTOR = 2.0
REFERENCE_CACHE_ENV = "HARNESS_CACHE"
REFERENCE_CACHE = ".harness-cache"

__all__ = ["BACKENDS", "ENERGY_POLICIES", "EXPORT_FORMATS", "FIT_ITERATIONS", "FIT_METHODS", "FIT_PARAMETERS",
           "GEOMETRIES", "HIGHER_IS_BETTER", "IMAGE_FORMATS", "IMPORT_FOV", "IMPORT_VIEW", "INTERPOLATED_SHADINGS",
           "INTERPOLATIONS", "MASK_NAMES", "MESH_FORMATS", "MODES", "PHOTOMETRIC_MAX_CONDITION", "PLAN_NAMES",
           "PRECISIONS", "RASTER_AOVS", "REFERENCE_CACHE", "REFERENCE_CACHE_ENV", "REPORT_MASKS", "SHADINGS",
           "SWEEP_MASKS", "TERMS", "VALIDATE_BASELINE_FACTOR", "VALIDATE_TIMEOUT", "specular_models"]
