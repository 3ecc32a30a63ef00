"""The model, each part once: specular models, shading methods, terms, real pipelines' conventions, integrator
modes, the spot cone's edge, masks and metrics.

Pure Python (no NumPy, Mitsuba or numba) at the bottom of the stack: ``plugins/`` and every layer of ``harness``
read it, it imports neither. Specular models, shading methods and metrics are descriptors carrying what the
layers above need to list, label, validate, export and pack them; terms, modes and masks are names in order.
What a backend computes for a specular model is that backend's kernel, looked up by name with
:func:`kernel_for`, so that a model without one is refused in words, not shaded as another.

Adding a specular model is one :class:`SpecularModel` passed to :func:`register_specular_model`, then one
kernel per independent backend (the float64 oracle and its error model, the Dr.Jit BSDF, the numba shader, the
GLSL baseline), each with its equality test. ``tests/test_registry.py`` registers a toy model and checks that
every place that lists models lists it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass


@dataclass(frozen=True)
class Parameter:
    """A material parameter of a model: its default and valid range ``[low, high]``."""

    name: str
    default: float
    low: float = -math.inf
    high: float = math.inf


@dataclass(frozen=True)
class SpecularModel:
    """A specular term ``ks·cosⁿ(angle)``: which angle, and what the layers above say and store of it.

    ``code`` is the model's value in the material rows of the kernel layouts (numba, GLSL): dense from 0, in
    registration order, so that a kernel dispatches on an integer.
    """

    name: str
    #: The report's name, e.g. ``Phong (R·V)ⁿ``.
    label: str
    #: The lobe in words, for sentences like "its specular term is Blinn-Phong's (N·H)ⁿ".
    lobe: str
    #: The exported rule (``scene.json``'s ``shading_rules.specular``), for another renderer's author.
    formula: str
    code: int
    parameters: tuple[Parameter, ...] = (
        Parameter("n", 10.0, 0.0),)  # the exponent: the larger, the smaller and sharper the highlight

    def parameter(self, name: str) -> Parameter:
        return next(p for p in self.parameters if p.name == name)


@dataclass(frozen=True)
class ShadingMethod:
    """How a rasterizer applies the model across a polygon (the seed's flat, Gouraud and Phong shading)."""

    name: str
    label: str
    #: The exported rule (``scene.json``'s ``shading_rules``).
    rule: str
    #: What a renderer's image shows it did, for validate's sentences: "this renderer <does> in its … mode".
    does: str
    #: Whether it interpolates across the triangle (and so has an interpolation: screen or perspective).
    interpolates: bool
    #: The ways validate renders it as a candidate, the most per-pixel first: flat per pixel with the face
    #: normal or at the centroid; Gouraud and Phong with either interpolation. Each is the method, a free choice
    #: of its implementation.
    variants: tuple[str, ...]
    #: Ways real pipelines call this method that are another one (OpenGL's provoking-vertex flat shading):
    #: validate renders them as candidates too, and names them (:data:`CONVENTIONS`).
    deviations: tuple[str, ...] = ()


@dataclass(frozen=True)
class Metric:
    """An image comparison metric: its label, which way is better, and the values it can take."""

    name: str
    label: str
    higher_is_better: bool
    description: str
    low: float = 0.0
    high: float = math.inf


_SPECULAR: dict[str, SpecularModel] = {}


def register_specular_model(model: SpecularModel) -> SpecularModel:
    """Add ``model``; its ``code`` must be the next free one and its name new."""
    if model.name in _SPECULAR:
        raise ValueError(f"specular model {model.name!r} is registered already")
    if model.code != len(_SPECULAR):
        raise ValueError(f"specular model {model.name!r}: code must be {len(_SPECULAR)}, got {model.code}")
    _SPECULAR[model.name] = model
    return model


def unregister_specular_model(name: str) -> None:
    """Remove the last registered model (a test's toy model); the built-in ones stay."""
    if name in _BUILTIN_SPECULAR or name not in _SPECULAR or next(reversed(_SPECULAR)) != name:
        raise ValueError(f"specular model {name!r}: only the last registered, not built-in model can be removed")
    del _SPECULAR[name]


def specular_models() -> tuple[str, ...]:
    """The registered specular models' names, in code order (the seed's Phong first: the default)."""
    return tuple(_SPECULAR)


def specular_model(name: str) -> SpecularModel:
    """The descriptor of specular model ``name``."""
    try:
        return _SPECULAR[name]
    except KeyError:
        raise ValueError(f"model: must be one of {', '.join(_SPECULAR)}, got {name!r}") from None


def kernel_for(backend: str, kernels: Mapping[str, object], name: str):
    """``kernels[name]``, the kernel of specular model ``name`` in ``backend``; a registered model that the
    backend has no kernel for is refused with a sentence that says so."""
    specular_model(name)
    if name not in kernels:
        raise ValueError(f"model: {backend} has no kernel for the specular model {name!r} "
                         f"(it has {', '.join(kernels)})")
    return kernels[name]


register_specular_model(SpecularModel(
    "phong", "Phong (R·V)ⁿ", "Phong's (R·V)ⁿ",
    "spec = cos_alpha^n, cos_alpha = R.V, R = 2(N.L)N - L; 0 where R.V <= 0 (n = 0: 1 where R.V > 0)", 0))
register_specular_model(SpecularModel(
    "blinn-phong", "Blinn-Phong (N·H)ⁿ", "Blinn-Phong's (N·H)ⁿ",
    "spec = cos_beta^n, cos_beta = N.H, H = unit(L + V); 0 where N.H <= 0 and where L + V = 0 (no half vector); "
    "n = 0: 1 where N.H > 0", 1))
_BUILTIN_SPECULAR = frozenset(_SPECULAR)
#: The seed's specular model, the default of a material.
DEFAULT_SPECULAR_MODEL = "phong"

#: How the rasterizer interpolates across a triangle: linearly in screen space (the seed's scanline
#: formulas) or perspective-correctly (linearly on the surface, as Mitsuba does).
INTERPOLATIONS = ("screen", "perspective")

SHADING_METHODS: dict[str, ShadingMethod] = {method.name: method for method in (
    ShadingMethod("flat", "Flat",
                  "one value per triangle: the model at its centroid with its unit geometric normal "
                  "(cross(b - a, c - a), negated where it points against the sum of its vertex normals)",
                  "one value per triangle", False, ("per pixel", "centroid"), ("provoking last", "provoking first")),
    ShadingMethod("gouraud", "Gouraud",
                  "the model at every vertex with its vertex normal; the three values are interpolated "
                  "linearly in screen space across the triangle",
                  "lights the vertices and interpolates", True, INTERPOLATIONS),
    ShadingMethod("phong", "Phong",
                  "the vertex normals are interpolated linearly in screen space and renormalised; the model runs "
                  "per pixel at the pixel's perspective-correct world position",
                  "lights per pixel", True, INTERPOLATIONS),
)}
#: The shading methods in the seed's order: one value per polygon; the model at the vertices, interpolated;
#: the normals interpolated and the model at every pixel.
SHADINGS = tuple(SHADING_METHODS)
#: The shading methods that interpolate across a triangle (Gouraud its colours, Phong its normals).
INTERPOLATED_SHADINGS = tuple(name for name, method in SHADING_METHODS.items() if method.interpolates)

#: The local model's terms (ka·Ia, kd·cosθ, ks·cosⁿα), in the integrator's AOV order.
TERMS = ("ambient", "diffuse", "specular")


@dataclass(frozen=True)
class Convention:
    """A way real pipelines make an image other than the scene's model says: one value of one factor of
    :data:`PIPELINE_FACTORS`, with what validate calls it and says of it."""

    factor: str
    value: str
    #: In a candidate's name, e.g. ``phong, screen, infinite viewer``.
    label: str
    #: For validate's sentences ("this renderer <means>"); ``{value}`` is the fitted value where there is one
    #: (``{top}`` the scene's own),
    #: ``{standard}`` the output format's own curve.
    means: str


#: The factors of a renderer's pipeline that validate identifies one by one, in the order it fits them: the
#: transfer curve of its output, how it clamps the terms, where its viewer is, a limit on exponents, the shading
#: method, the specular model, whether the specular term is gated by N·L > 0.
PIPELINE_FACTORS = ("transfer", "clamp", "viewer", "exponent_limit", "shading", "specular_model", "gating")
#: Each factor's value in the scene's model ("format": the output format's own curve, sRGB for a PNG and
#: none for float; "shading" and "specular_model" are the scene's).
STANDARD_CONVENTIONS = {"transfer": "format", "clamp": "none", "viewer": "local", "exponent_limit": "none",
                        "gating": "gated"}


def _by_factor(*conventions: Convention) -> dict[str, dict[str, Convention]]:
    out: dict[str, dict[str, Convention]] = {}
    for convention in conventions:
        out.setdefault(convention.factor, {})[convention.value] = convention
    return out


#: Each factor's values other than the scene's, by factor and value.
CONVENTIONS = _by_factor(
    Convention("transfer", "linear", "linear codes",
               "writes linear values as the file's codes, without the sRGB encoding a PNG holds (it displays too "
               "dark)"),
    Convention("transfer", "srgb", "sRGB-encoded", "encodes its float output with the sRGB curve (a float image "
               "holds linear values)"),
    Convention("transfer", "gamma", "γ {value}", "encodes its output with a power curve γ = {value} instead of "
               "{standard}"),
    # The smaller claim first: where the specular term alone never exceeds 1 the two render alike, and the
    # first is named (its words do not say whether the specular term is clamped).
    Convention("clamp", "diffuse", "saturated diffuse",
               "saturates ambient + diffuse to 1 before adding the specular term (as OpenGL's "
               "GL_SEPARATE_SPECULAR_COLOR and many generated shaders do)"),
    Convention("clamp", "terms", "separate specular",
               "clamps ambient + diffuse and the specular term each to 1 before adding them (OpenGL's "
               "GL_SEPARATE_SPECULAR_COLOR)"),
    Convention("clamp", "sum", "clamped colour",
               "clamps its colour to 1 where it evaluates the model (per vertex in Gouraud mode, as OpenGL's "
               "fixed function does), not in the framebuffer"),
    Convention("viewer", "infinite", "infinite viewer",
               "lights with the viewer at infinity (OpenGL's default GL_LIGHT_MODEL_LOCAL_VIEWER = false: "
               "V = (0, 0, 1) in eye space), not at the camera"),
    Convention("exponent_limit", "limited", "n ≤ {value}",
               "uses exponents of at most {value} where the scene's reach {top} (a limit, as OpenGL's fixed function "
               "clamps shininess and spot exponents to 128, or a wrong n)"),
    Convention("shading", "provoking last", "provoking last",
               "gives each triangle the colour of its last vertex, lit with that vertex's normal (OpenGL's GL_FLAT "
               "with its default provoking vertex)"),
    Convention("shading", "provoking first", "provoking first",
               "gives each triangle the colour of its first vertex, lit with that vertex's normal (OpenGL's GL_FLAT "
               "with glProvokingVertex(GL_FIRST_VERTEX_CONVENTION))"),
    Convention("gating", "ungated", "ungated specular",
               "adds the specular term where N·L <= 0 (the light is behind the surface)"),
)

#: Mitsuba's integrator modes, the default first: the seed's local model (direct light only, deterministic at
#: each pixel centre), or path tracing with the same BSDFs and lights.
INTEGRATOR_MODES = ("direct", "path")
DEFAULT_INTEGRATOR_MODE = INTEGRATOR_MODES[0]
#: Former names of the modes, still read where a user or a stored file gives one: the local model was called
#: "phong", which is also a shading method and a specular model.
RENAMED_MODES = {"phong": "direct"}


def integrator_mode(name: str) -> str:
    """The mode ``name`` stands for: itself, or what a renamed mode (:data:`RENAMED_MODES`) is called now."""
    return RENAMED_MODES.get(name, name)
#: The Phong BSDF's flavours: the seed's model, or the energy-conserving modified Phong BRDF (path mode).
BSDF_MODES = ("classic", "normalized")


# Lights: what every backend computes alike for the scene format's spot cone.


def cone_edge(cutoff: float) -> float:
    """``1 - cos(cutoff)`` for a spot's cone half-angle in degrees, exact at 0, 90 and 180 degrees.

    The one definition of the cone's edge, for every backend: a point is inside when ``1 - cos(psi) =
    |axis + to_light|^2 / 2 <= cone_edge(cutoff)``, so that ``psi = cutoff`` is inside everywhere.
    ``2 sin^2(cutoff / 2)`` below 90 degrees (no cancellation for narrow cones), ``1 + sin(cutoff - 90)`` from
    90 on: ``radians(90)`` is below pi/2, so ``2 sin^2(radians(45)) = 1 - 2e-16`` would put points exactly
    90 degrees off the axis outside a 90-degree cone in float64 (scalar Mitsuba variants run in float64).
    """
    if cutoff < 90.0:
        return 2.0 * math.sin(math.radians(cutoff) / 2) ** 2
    return 1.0 + math.sin(math.radians(cutoff - 90.0))


#: Every mask name (``object_<id>`` and ``shadow_<k>`` stand for their families): the whole image, the pixels
#: the reference covers and leaves empty, the band around an object's outline, the band along a depth step of
#: one object's own geometry (a spout in front of its body), the covered pixels off both bands, one object,
#: where the specular term is a large share of the light, covered pixels some light does not reach; from
#: per-light shadow AOVs the pixels in shadow of any light, of light k, and those every light reaches; the
#: pixels a display-referred image clipped.
MASK_NAMES = ("all", "covered", "background", "silhouette_band", "self_occlusion_band", "interior", "object_<id>",
              "highlight", "shadowed", "shadow", "shadow_<k>", "lit", "clipped")
#: The masks the demo's report shows per scene (every mask is in metrics.json); both edge bands, as what the
#: interior leaves out.
REPORT_MASKS = ("all", "interior", "silhouette_band", "self_occlusion_band", "highlight", "shadowed")
#: The masks that validate's default thresholds check: both edge bands are left out because coverage of the
#: pixels an edge passes within a rounding error of is decided differently by every rasterizer (GPUs snap
#: vertices to 1/256 pixel), and a single such pixel outweighs all shading differences; along a self-occlusion
#: step, as along an outline, it decides which surface a pixel shows.
CHECK_MASKS = ("interior", "highlight")
#: The masks the sweep measures each configuration's error over: both edge bands, where coverage (SSAA,
#: resolution) rather than shading decides the error.
SWEEP_MASKS = ("all", "interior", "silhouette_band", "self_occlusion_band", "highlight")

METRIC_INFO: dict[str, Metric] = {metric.name: metric for metric in (
    Metric("rmse", "RMSE", False, "Root mean square difference of linear RGB."),
    Metric("max_abs", "max |Δ|", False, "Largest absolute difference of any channel."),
    Metric("psnr", "PSNR dB", True, "Peak signal-to-noise ratio against the reference's maximum.", -math.inf),
    Metric("ssim", "SSIM", True, "Structural similarity (scikit-image).", -1.0, 1.0),
    Metric("flip", "FLIP", False, "NVIDIA FLIP on the sRGB previews at 67 pixels per degree (0 = identical).",
           0.0, 1.0),
    Metric("delta_e", "ΔE00", False, "Mean CIEDE2000 colour difference."),
)}
#: The metrics for which a larger value is better (a threshold on them is a minimum).
HIGHER_IS_BETTER = frozenset(name for name, metric in METRIC_INFO.items() if metric.higher_is_better)
