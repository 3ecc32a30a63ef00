r"""How far a finite-precision backend may be from the float64 oracle: error bounds from precision and conditioning.

This is the one error model that every judge uses (``harness stability``, the plugin, rasterizer and reference
tests). For each point, term (ambient, diffuse, specular) and channel, :func:`term_bounds` returns an interval
``[low, high]`` that holds every value a backend computing in a given precision may return for the oracle's
inputs. It is the oracle's own chain of formulas evaluated at the ends of the intervals of its intermediate
quantities, each widened by the rounding that the backend's arithmetic adds at that step:

1. Unit vectors. A backend rounds the eye, light positions and directions to its precision (unit roundoff u)
   and subtracts and normalises in it, so

   - V = unit(eye − p) is off by ΔV = (u·(|eye| + |p| + |eye − p|) + δp) / |eye − p| + NORMALIZE_ULPS·u,
   - L = unit(q − p) (a point or spot light at q) by ΔL = (u·(|q| + |p| + d) + δp) / d + NORMALIZE_ULPS·u,
     d = |q − p|; a directional light's L by NORMALIZE_ULPS·u,
   - N by δn + NORMALIZE_ULPS·u,

   where δp and δn are how far the point and normal the backend shaded may lie from those the oracle is given
   (:class:`Precision`); FRAME_ULPS·u is added to each for Mitsuba's rotations into the shading frame.
2. cosθ = N·L: Δc = ΔN + ΔL + DOT_ULPS·u.
3. R − V with R = 2(N·L)N − L: Δr = 2Δc + 2|cosθ|·ΔN + ΔL + ΔV + COMBINE_ULPS·u·(2|cosθ| + 2); and
   h = 1 − cosα = |R − V|²/2, whose error is Δh = √(2h)·Δr + Δr²/2 + DOT_ULPS·u·h (the square of a small
   vector, not 1 − R·V: this is what keeps cosⁿα conditioned at the highlight's centre).
   For Blinn-Phong (``model = "blinn-phong"``) h = 1 − cosβ = |N − H|²/2 with H = unit(L + V) instead: L + V is
   off by ΔL + ΔV, which normalising turns into an angle ΔH = (ΔL + ΔV)/|L + V| + (COMBINE_ULPS + NORMALIZE_ULPS)·u
   (the sum's own rounding is relative to it), and N − H by ΔN + ΔH + COMBINE_ULPS·u (:func:`_half_vector_h`).
   As L → −V, |L + V| → 0 and H is undetermined: where ΔH >= 1 the point is at a threshold of the model and its
   interval spans every value.
4. cosⁿα = (1 − h)ⁿ is monotone in h and n, so its interval is its value at the ends of h ± Δh and n(1 ± u),
   times exp(±ε) for the evaluation exp(n·log1p(−h)) itself, ε = EXP_ULPS·u + (LOG1P_ULPS + 2)·u·|n·log1p(−h)|.
   To first order the width is n·cosⁿ⁻¹α·Δ(cosα): small where the model is well conditioned, and as wide as
   the model allows where it is not — n < 1 as cosα → 0 (the seed's 0⁰ = 1 makes n = 0 a step), and n so large
   that Δh spans the whole highlight (n ≳ 1e9 in float32).
5. The spot cone: h_ψ = |axis + L|²/2 with error √(2h_ψ)·Δa + Δa²/2 + DOT_ULPS·u·h_ψ, Δa = ΔL + NORMALIZE_ULPS·u;
   inside where h_ψ <= 1 − cos(cutoff) (:func:`harness.registry.cone_edge`, rounded: relative u). Where h_ψ ± Δ
   straddles the edge the light may be in or out: the interval reaches down to 0. The falloff (1 − h_ψ)^e as cosⁿα.
6. Attenuation 1/(c0 + c1·d + c2·d²) is monotone in d: its value at d ± Δd, Δd = u·(|q| + |p| + d) + δp +
   NORMALIZE_ULPS·u·d, widened by ATTENUATION_ULPS·u. A point within Δd of a point light may be "at" it
   (no direction, no light): the interval reaches down to 0, and up to inf where c0 = 0.
7. cosθ <= 0 adds no light (neither term): where cosθ ± Δc straddles 0 the interval reaches down to 0.
   A shadow ray whose answer is uncertain (:func:`harness.shading.visibility.uncertain_visibility` says which)
   likewise.
8. Products and sums of non-negative factors: relative PRODUCT_ULPS·u per light, u per light summed, and one
   rounding to the output type (whose values below its smallest normal number may come back as 0). A partial
   product that falls below the smallest normal number s loses its relative precision (subnormals; Dr.Jit
   flushes them to 0). Whatever the order of the products, no partial product is smaller than the product of
   the factors below 1; only where that is below s may the term come back as 0, or as much as
   PRODUCT_ULPS·s × (the product of the factors above 1) too large.

The oracle itself computes in float64: u is the backend's unit roundoff plus float64's, so a float64 backend
is judged against float64 rounding of the oracle too.

The constants count roundings of each step, with margin (each docstring says what it counts); they were not
tuned to what passed. How tight the bounds are is measured (``harness stability`` reports the largest
error / allowed ratio) and tested: the bounds are narrow enough to reject the textbook float32 ``pow(R·V, n)``
at n = 1e6, a skipped reflection and a misplaced light.

Where the interval is wider than :data:`ACCURATE_FRACTION` of the scale a judge uses, the precision cannot
pin the value down: such points are *bounded only* (a backend must still lie in the interval, which then says
little more than 0 <= value <= bound) and are counted apart, never as accurate passes.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from harness.registry import cone_edge, kernel_for
from harness.scene import model as m
from harness.shading.oracle import ShadingTerms, light_at, shade

#: Unit roundoff of each precision: half the spacing of the numbers just above 1.
UNIT_ROUNDOFF = {"float32": 2.0**-24, "float64": 2.0**-53}
#: Largest finite value of each output type.
OUTPUT_MAX = {"float32": float(np.finfo(np.float32).max), "float64": float(np.finfo(np.float64).max)}
#: Normalising a vector x: the length costs 3 products and 2 sums (3u on |x|², 1.5u after the square root),
#: the scaling by the largest component and the square root one each, the division one: 6u on the unit vector.
NORMALIZE_ULPS = 6.0
#: A dot product of two unit vectors: 3 products and 2 sums of terms whose magnitudes sum to at most 1.
DOT_ULPS = 3.0
#: Mitsuba's ``to_local`` / ``to_world``: three dot products with the frame's unit vectors, and the frame's own
#: construction from the normal (its tangents are unit vectors to a few u).
FRAME_ULPS = 4.0
#: R − V = 2(N·L)N − L − V per component: a product, a doubling and two sums of O(1) terms.
COMBINE_ULPS = 4.0
#: log1p: Goldberg's log(u)·x/(u − 1) in the plugins (log, product, quotient, u = 1 + x), libm's elsewhere.
LOG1P_ULPS = 4.0
#: exp: the libm or Dr.Jit implementation (a few ulps) plus the rounding of its result.
EXP_ULPS = 4.0
#: 1/(c0 + c1·d + c2·d²): the rounding of c0, c1, c2, two products, d², two sums and the reciprocal.
ATTENUATION_ULPS = 8.0
#: Ip·att·cone·k·factor: four products, and Mitsuba's extra product of the emitter's value with the BSDF's.
PRODUCT_ULPS = 6.0
#: Below this fraction of its scale an error bound is called accurate: an 8-bit sRGB step at the top of the
#: range is 1 − decode(254/255) = 0.87 % of it, so an error under 1/128 of the scale cannot move a displayed
#: pixel of that brightness by a level. Wider bounds say the precision cannot pin the value down.
ACCURATE_FRACTION = 1.0 / 128.0



@dataclass(frozen=True)
class Precision:
    """How a backend computed the values being judged.

    Attributes
    ----------
    arithmetic : {"float32", "float64"}
        The precision it computes in.
    output : {"float32", "float64"} or None
        The type its results were stored in (default: ``arithmetic``).
    position_error : float
        How far (relative to |p|) the point it shaded may lie from the point the oracle is given: 0 when the
        oracle gets the backend's own points, the output's u for points read back from a float32 AOV that
        was computed in float64.
    normal_error : float
        The same for the unit normal, absolute.
    frame : bool
        Whether the backend rotates directions into a local shading frame (Mitsuba's BSDFs do).
    """

    arithmetic: str = "float32"
    output: str | None = None
    position_error: float = 0.0
    normal_error: float = 0.0
    frame: bool = False

    def __post_init__(self):
        for name in ("arithmetic", "output"):
            value = getattr(self, name)
            if value is not None and value not in UNIT_ROUNDOFF:
                raise ValueError(f"{name}: must be one of {tuple(UNIT_ROUNDOFF)}, got {value!r}")

    @property
    def output_type(self) -> str:
        return self.output or self.arithmetic

    @property
    def u(self) -> float:
        """The unit roundoff the bounds use: the backend's plus the oracle's own (float64)."""
        return UNIT_ROUNDOFF[self.arithmetic] + UNIT_ROUNDOFF["float64"]

    @property
    def unit_ulps(self) -> float:
        """Error of a unit vector the backend computed from exact inputs, in u (normalisation, frame)."""
        return NORMALIZE_ULPS + (FRAME_ULPS if self.frame else 0.0)


#: Precisions of the backends at the points they were asked to shade: Mitsuba (float32, local shading frames)
#: and the rasterizer's two.
MITSUBA = Precision("float32", frame=True)
RASTER_FLOAT32 = Precision("float32")
RASTER_FLOAT64 = Precision("float64")


def render_precision(backend: str, arithmetic: str = "float32") -> Precision:
    """The precision of a render judged at its own float32 AOVs (position, normal).

    Mitsuba's AOVs are the float32 points and normals it shaded; the rasterizer shades its own float32 or
    float64 points and normals and stores them rounded to float32, which counts as input error.
    """
    if backend == "mitsuba":
        return MITSUBA
    u32 = UNIT_ROUNDOFF["float32"]
    return Precision(arithmetic, output="float32", position_error=u32, normal_error=u32)


@dataclass(frozen=True)
class TermBounds:
    """Per point (N), term (ambient, diffuse, specular) and channel: the interval a backend's value must lie in.

    ``value`` is the oracle's; ``low <= value <= high`` (up to float64 rounding of the oracle). ``threshold``
    (N,) marks the points within rounding of one of the model's decisions (cosθ = 0, the cone's edge, a light
    at the point, cosα = 0 for n < 1, a shadow ray's answer): their interval is wide in any precision, which
    a judge tells apart from a precision that cannot aim.
    """

    value: np.ndarray
    low: np.ndarray
    high: np.ndarray
    threshold: np.ndarray | None = None

    @property
    def width(self) -> np.ndarray:
        with np.errstate(invalid="ignore"):
            return self.high - self.low

    def contains(self, values: np.ndarray, floor: float = 0.0) -> np.ndarray:
        """Where ``values`` (N, 3, 3) lie in their interval (``floor``: an absolute slack, e.g. underflow)."""
        values = np.asarray(values, dtype=np.float64)
        with np.errstate(invalid="ignore"):
            return (values >= self.low - floor) & (values <= self.high + floor)

    def accurate(self, scale: float | np.ndarray) -> np.ndarray:
        """Where the interval is narrower than :data:`ACCURATE_FRACTION` of ``scale`` (module docstring)."""
        with np.errstate(invalid="ignore"):
            return self.width <= ACCURATE_FRACTION * np.asarray(scale)


# -- intervals of the model's factors ------------------------------------------------------------------------

def power_interval(h_low, h_high, exponent: float, u: float, *, tiny: float = 0.0,
                   zero_exponent_is_one_everywhere: bool = False):
    """The interval of (1 − h)^e over h in [h_low, h_high] and e in e·(1 ± u), with its evaluation error.

    (1 − h)^e is 0 where h >= 1 (the cosine is not positive), except that with ``zero_exponent_is_one_everywhere``
    e = 0 gives 1 there too (a spot's flat falloff over a cone wider than 90°). ``tiny``: the absolute error of a
    result below the arithmetic's smallest normal number (:func:`_tiny`). Returns (low, high).
    """
    h_low = np.maximum(np.asarray(h_low, dtype=np.float64), 0.0)
    h_high = np.asarray(h_high, dtype=np.float64)
    if exponent == 0:
        one = np.ones(np.broadcast(h_low, h_high).shape)
        if zero_exponent_is_one_everywhere:
            return one, one
        return np.where(h_high < 1.0, one, 0.0), np.where(h_low < 1.0, one, 0.0)
    e_low, e_high = exponent * (1 - u), exponent * (1 + u)

    def power(h, e):
        positive = h < 1.0
        with np.errstate(divide="ignore", invalid="ignore"):
            log = np.log1p(-np.where(positive, h, 0.0))
            value = np.where(positive, np.exp(e * log), 0.0)
            slack = EXP_ULPS * u + (LOG1P_ULPS + 2) * u * np.abs(e * log)
        return value, slack

    high, slack_high = power(h_low, e_low)  # (1 − h)^e decreases with h and, as 1 − h <= 1, with e
    low, slack_low = power(h_high, e_high)
    with np.errstate(over="ignore"):
        grown = np.where(high > 0, high * np.exp(np.minimum(slack_high, 700.0)) + tiny, 0.0)
    return np.maximum(low * np.exp(-slack_low) - tiny, 0.0), np.minimum(grown, np.where(high > 0, 1.0, 0.0))


def _tiny(precision: Precision) -> float:
    """The absolute error of a result below the smallest normal number of the arithmetic: that number itself.

    Subnormals have no relative precision, and Dr.Jit's LLVM kernels flush them to zero (FTZ), so any value
    below the smallest normal may come back as 0.
    """
    return float(np.finfo(np.dtype(precision.arithmetic)).tiny)


def _square_half_interval(h, delta, u):
    """h = |x|²/2 of a vector x known to within ``delta``: (h_low, h_high)."""
    h = np.asarray(h, dtype=np.float64)
    with np.errstate(over="ignore", invalid="ignore"):  # delta = inf: H undetermined, the interval is everything
        err = np.sqrt(2.0 * h) * delta + 0.5 * delta * delta + DOT_ULPS * u * h
    return np.maximum(h - err, 0.0), h + err


def _norm(v: np.ndarray) -> np.ndarray:
    return np.linalg.norm(v, axis=-1)


@dataclass(frozen=True)
class Arriving:
    """What one light delivers at points (N): the interval of att × cone (``scale_low``, ``scale_high``), the
    oracle's unit direction to the light and distance with their errors, and the threshold mask."""

    scale_low: np.ndarray
    scale_high: np.ndarray
    to_light: np.ndarray
    dist: np.ndarray
    light_error: np.ndarray
    dist_error: np.ndarray
    threshold: np.ndarray

    def intensity_bounds(self, light: m.Light, precision: Precision = None) -> tuple[np.ndarray, np.ndarray]:
        """(N, 3) low and high of Ip·att·cone (an emitter's value there), with one product's rounding."""
        intensity = np.asarray(light.intensity, dtype=np.float64)
        with np.errstate(invalid="ignore", over="ignore"):
            low = _times(self.scale_low[:, None], intensity[None])
            high = np.where(intensity > 0, self.scale_high[:, None] * intensity, 0.0)
        return _underflow(low, high, _tiny(precision or MITSUBA),
                          [(intensity[None], intensity[None]), (self.scale_low[:, None], self.scale_high[:, None])])


def arriving(light: m.Light, p_world: np.ndarray, precision: Precision = MITSUBA,
             position_error: float | np.ndarray = 0.0) -> Arriving:
    """Steps 1, 5 and 6 of the module docstring for one light at points (N, 3): attenuation, cone, direction."""
    p = np.asarray(p_world, dtype=np.float64).reshape(-1, 3)
    position_error = precision.position_error * _norm(p) + np.asarray(position_error, dtype=np.float64)
    u = precision.u
    unit = precision.unit_ulps * u
    tiny = _tiny(precision)
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        to_light, _, dist = light_at(light, p)
    count = len(p)
    scale_low, scale_high = np.ones(count), np.ones(count)
    threshold = np.zeros(count, dtype=bool)
    if isinstance(light, m.DirectionalLight):
        light_error = np.full(count, unit)
        d_error = np.zeros(count)
        at_light = np.zeros(count, dtype=bool)
    else:
        q = np.asarray(light.position, dtype=np.float64)
        magnitude = u * (_norm(q) + _norm(p) + dist) + position_error
        with np.errstate(divide="ignore", invalid="ignore"):
            light_error = np.where(dist > 0, magnitude / dist + unit, np.inf)
        d_error = magnitude + NORMALIZE_ULPS * u * dist
        d_low, d_high = np.maximum(dist - d_error, 0.0), dist + d_error
        at_light = d_low <= 0  # within rounding of the light: a backend may find no direction and no light
        c0, c1, c2 = light.attenuation
        with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
            scale_low = 1.0 / ((c0 + c1 * d_high + c2 * d_high * d_high) * (1 + ATTENUATION_ULPS * u))
            denominator = (c0 + c1 * d_low + c2 * d_low * d_low) * (1 - ATTENUATION_ULPS * u)
            scale_high = np.where(denominator > 0, 1.0 / denominator, np.inf)
        if isinstance(light, m.SpotLight):
            axis = np.asarray(light.direction, dtype=np.float64)
            axis = axis / np.linalg.norm(axis)
            with np.errstate(invalid="ignore"):
                h = 0.5 * np.einsum("ij,ij->i", axis + to_light, axis + to_light)
            h = np.nan_to_num(h, nan=0.0)
            h_low, h_high = _square_half_interval(h, light_error + NORMALIZE_ULPS * u + 2 * u, u)
            edge = cone_edge(light.cutoff)
            surely_in, maybe_in = h_high <= edge * (1 - u), h_low <= edge * (1 + u)
            threshold |= maybe_in & ~surely_in
            if light.exponent < 1:  # 0⁰ = 1 beyond 90°, and a vertical rise at cosψ = 0 for 0 < e < 1
                threshold |= maybe_in & (h_low < 1) & (h_high >= 1)
            fall_low, fall_high = power_interval(h_low, h_high, light.exponent, u, tiny=tiny,
                                                 zero_exponent_is_one_everywhere=True)
            scale_low = scale_low * np.where(surely_in, fall_low, 0.0)
            scale_high = scale_high * np.where(maybe_in, fall_high, 0.0)
        scale_low = np.where(at_light, 0.0, scale_low)
        threshold |= at_light
    product = 1 + u  # the product att × cone
    return Arriving(scale_low / product, scale_high * product, np.nan_to_num(to_light), dist,
                    np.broadcast_to(light_error, (count,)), d_error, threshold)


def _mirror_gap(normal, to_light, view, cos_theta, cos_error, normal_error, light_error, view_error, u):
    """Phong's h = 1 − cosα = |R − V|²/2, R = 2(N·L)N − L, and the error of R − V (module docstring, step 3)."""
    mirror = 2.0 * cos_theta[:, None] * normal - to_light
    r_error = (2 * cos_error + 2 * np.abs(cos_theta) * normal_error + light_error + view_error
               + COMBINE_ULPS * u * (2 * np.abs(cos_theta) + 2))
    with np.errstate(invalid="ignore"):
        h = 0.5 * np.einsum("ij,ij->i", mirror - view, mirror - view)
    return h, r_error, np.zeros(len(h), dtype=bool)


def _half_vector_gap(normal, to_light, view, cos_theta, cos_error, normal_error, light_error, view_error, u):
    """Blinn-Phong's h = 1 − cosβ = |N − H|²/2 (:func:`_half_vector_h`)."""
    return _half_vector_h(normal, to_light, view, normal_error, light_error, view_error, u)


#: Each specular model's h = 1 − cos(angle) with its error and where it is undetermined, per point:
#: ``gap(N, L, V, cosθ, Δc, ΔN, ΔL, ΔV, u) -> (h, Δ, undefined)``.
SPECULAR_GAPS: dict[str, Callable] = {"phong": _mirror_gap, "blinn-phong": _half_vector_gap}


def _local_mirror_gap(wi, wo, u):
    mirror = wo * [-1.0, -1.0, 1.0]
    h = 0.5 * np.einsum("ij,ij->i", mirror - wi, mirror - wi)
    return h, COMBINE_ULPS * u * (_norm(wo) + _norm(wi)), np.zeros(len(wi), dtype=bool)


def _local_half_vector_gap(wi, wo, u):
    # The same H = unit(wi + wo) for the oracle and the BSDF from the same (exact) inputs: only the BSDF's sum,
    # normalisation and N − H count.
    exact = np.zeros(len(wi))
    return _half_vector_h(np.tile([0.0, 0.0, 1.0], (len(wi), 1)), wo, wi, exact, exact, exact, u)


#: :data:`SPECULAR_GAPS` in a BSDF's local frame (N = +z) for exact directions: ``gap(wi, wo, u)``.
LOCAL_SPECULAR_GAPS: dict[str, Callable] = {"phong": _local_mirror_gap, "blinn-phong": _local_half_vector_gap}


def _light_bounds(light: m.Light, p: np.ndarray, normal: np.ndarray, view: np.ndarray, view_error: np.ndarray,
                  normal_error: np.ndarray, material: m.Material, precision: Precision, position_error: np.ndarray):
    """Per point (N, 3): (diffuse low, diffuse high, specular low, specular high) of one light, ignoring shadows,
    the (N,) threshold mask, and the oracle's direction to the light and distance (for shadow rays)."""
    u = precision.u
    tiny = _tiny(precision)
    intensity = np.asarray(light.intensity, dtype=np.float64)
    light_part = arriving(light, p, replace(precision, position_error=0.0), position_error)
    scale_low, scale_high, to_light = light_part.scale_low, light_part.scale_high, light_part.to_light
    light_error, threshold, dist = light_part.light_error, light_part.threshold.copy(), light_part.dist
    cos_theta = np.einsum("ij,ij->i", normal, to_light)
    cos_error = normal_error + light_error + DOT_ULPS * u
    c_low, c_high = cos_theta - cos_error, cos_theta + cos_error
    gap = kernel_for("the error model", SPECULAR_GAPS, material.model)
    h, r_error, undefined = gap(normal, to_light, view, cos_theta, cos_error, normal_error, light_error, view_error, u)
    threshold |= undefined
    h_low, h_high = _square_half_interval(h, r_error, u)
    spec_low, spec_high = power_interval(h_low, h_high, material.n, u, tiny=tiny)
    threshold |= (c_low <= 0) & (c_high > 0)
    if material.n < 1:  # the step of 0⁰ = 1 at cosα = 0, and a vertical rise there for 0 < n < 1
        threshold |= (c_high > 0) & (h_low < 1) & (h_high >= 1)
    kd, ks = (np.asarray(c, dtype=np.float64) for c in (material.kd, material.ks))
    product_low, product_high = 1 - PRODUCT_ULPS * u, 1 + PRODUCT_ULPS * u
    surely_lit = c_low > 0
    maybe_lit = c_high > 0
    with np.errstate(invalid="ignore", over="ignore"):
        arriving_low = (scale_low * np.where(surely_lit, 1.0, 0.0))[:, None] * intensity
        arriving_high = (scale_high * np.where(maybe_lit, 1.0, 0.0))[:, None] * intensity
        diffuse_low = _times(arriving_low, kd * np.maximum(c_low, 0.0)[:, None]) * product_low
        diffuse_high = _times(arriving_high, kd * np.clip(c_high, 0.0, 1.0)[:, None]) * product_high
        specular_low = _times(arriving_low, ks * spec_low[:, None]) * product_low
        specular_high = _times(arriving_high, ks * spec_high[:, None]) * product_high
    factors = [(intensity[None], intensity[None]), (scale_low[:, None], scale_high[:, None])]
    diffuse_low, diffuse_high = _underflow(diffuse_low, diffuse_high, tiny, factors + [
        (kd[None], kd[None]), (np.maximum(c_low, 0.0)[:, None], np.clip(c_high, 0.0, 1.0)[:, None])])
    specular_low, specular_high = _underflow(specular_low, specular_high, tiny, factors + [
        (ks[None], ks[None]), (spec_low[:, None], spec_high[:, None])])
    return diffuse_low, diffuse_high, specular_low, specular_high, threshold, to_light, dist


def _half_vector_h(normal, to_light, view, normal_error, light_error, view_error, u):
    """Blinn-Phong's h = 1 − cosβ = |N − H|²/2, H = unit(L + V) (module docstring, step 3b), the error of N − H
    and the points where H's direction is undetermined (L + V within its error of 0: the model's threshold).

    L + V is off by ΔL + ΔV (its inputs' errors), which normalising turns into an angle (ΔL + ΔV)/|L + V|; the
    sum's own rounding is relative to the sum (COMBINE_ULPS·u, not amplified), normalising adds NORMALIZE_ULPS·u
    and N − H adds ΔN and one more COMBINE_ULPS·u. Where L + V = 0 exactly there is no half vector and the
    oracle gives 0 (h = 1).
    """
    total = to_light + view
    length = _norm(total)
    with np.errstate(invalid="ignore", divide="ignore"):
        half = np.where(length[:, None] > 0, total / length[:, None], 0.0)
        half_error = (light_error + view_error) / length + (COMBINE_ULPS + NORMALIZE_ULPS) * u
    difference = normal - half
    h = np.where(length > 0, 0.5 * np.einsum("ij,ij->i", difference, difference), 1.0)
    error = normal_error + half_error + COMBINE_ULPS * u
    return h, np.nan_to_num(error, nan=np.inf), ~(half_error < 1.0)


def _underflow(low, high, tiny: float, factors):
    """Widen a product's interval where some order of its products may underflow (module docstring, step 8).

    Whatever the order, no partial product is smaller than the product of the factors below 1; where even that
    (of the smallest plausible non-zero values) is at least ``tiny``, nothing underflows. Elsewhere a partial
    product may be flushed or rounded at ``tiny``'s scale and then scaled by the factors above 1: the result may
    be 0, or up to ``tiny`` × their product more than exact.
    """
    with np.errstate(over="ignore", invalid="ignore", under="ignore"):
        smallest, largest = 1.0, 1.0
        for f_low, f_high in factors:
            plausible = np.where(f_low > 0, f_low, f_high)  # an exact 0 stays 0; a straddle's other end is real
            smallest = smallest * np.minimum(plausible, 1.0)
            largest = largest * np.maximum(f_high, 1.0)
        lost = (smallest < tiny) & (high > 0)
        return np.where(lost, 0.0, low), np.where(lost, high + PRODUCT_ULPS * tiny * largest, high)


def _times(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b of non-negative factors, exactly 0 where either is 0 (never inf × 0 = NaN)."""
    with np.errstate(invalid="ignore", over="ignore"):
        return np.where((a > 0) & (b > 0), a * b, 0.0)


#: ``visibility(light, p_world, to_light, dist) -> (N,) bool``, the oracle's shadow test; when it also has
#: ``uncertain(light, p_world, to_light, dist, normal) -> (lit, certain)``
#: (:func:`harness.shading.visibility.uncertain_visibility`), the bounds leave the uncertain answers open.
Visibility = Callable[[m.Light, np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def term_bounds(scene: m.Scene, p_world: np.ndarray, n_world: np.ndarray, object_index: np.ndarray,
                precision: Precision = RASTER_FLOAT32, *, visibility: Visibility | None = None,
                position_error: float | np.ndarray = 0.0, normal_error: float | np.ndarray = 0.0) -> TermBounds:
    """The oracle's terms at points (N, 3) with normals (N, 3) on objects (N,) and the interval around each.

    Parameters
    ----------
    scene
        The scene (materials, lights, ambient, the camera's eye).
    p_world, n_world
        The points and normals the backend reports (its AOVs, or the points it was asked to shade).
    object_index
        Index into ``scene.objects`` of each point's object.
    precision
        How the backend computed (:class:`Precision`).
    visibility
        For lights with ``shadows = true`` (see :data:`Visibility`); None: no shadow rays.
    position_error, normal_error
        Absolute uncertainties of the points and normals (scalars or (N,)) on top of ``precision``'s, e.g. the
        points of another render that the oracle is evaluated at instead.

    Returns
    -------
    TermBounds
        (N, 3, 3) arrays [point, term, channel].
    """
    p = np.asarray(p_world, dtype=np.float64).reshape(-1, 3)
    raw_normal = np.asarray(n_world, dtype=np.float64).reshape(-1, 3)
    object_index = np.asarray(object_index).reshape(-1)
    count = len(p)
    u = precision.u
    unit = precision.unit_ulps * u
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    length = _norm(raw_normal)
    with np.errstate(invalid="ignore", divide="ignore"):
        normal = raw_normal / length[:, None]
        view = (eye - p) / _norm(eye - p)[:, None]
    normal_error = np.broadcast_to(precision.normal_error + unit + np.asarray(normal_error, dtype=np.float64),
                                   (count,))
    position_error = precision.position_error * _norm(p) + np.asarray(position_error, dtype=np.float64)
    view_distance = _norm(eye - p)
    with np.errstate(divide="ignore", invalid="ignore"):
        view_error = (u * (_norm(eye) + _norm(p) + view_distance) + position_error) / view_distance + unit
    value = np.zeros((count, 3, 3))
    low = np.zeros((count, 3, 3))
    high = np.zeros((count, 3, 3))
    threshold = np.zeros(count, dtype=bool)
    ambient = np.asarray(scene.ambient, dtype=np.float64)
    for obj in scene.objects:
        sel = object_index == obj.index
        if not sel.any():
            continue
        material = scene.material_of(obj)
        terms = shade(p[sel], raw_normal[sel], eye, material, scene.lights, ambient, visibility=visibility)
        value[sel] = np.stack([terms.ambient, terms.diffuse, terms.specular], axis=1)
        amb = np.asarray(material.ka, dtype=np.float64) * ambient
        low[sel, 0] = amb * (1 - 3 * u)
        high[sel, 0] = amb * (1 + 3 * u)
        for light in scene.lights:
            d_lo, d_hi, s_lo, s_hi, near, to_light, dist = _light_bounds(
                light, p[sel], normal[sel], view[sel], view_error[sel], normal_error[sel], material, precision,
                position_error[sel])
            if light.shadows and visibility is not None:
                if hasattr(visibility, "uncertain"):
                    lit, certain = visibility.uncertain(light, p[sel], to_light, dist, normal[sel])
                else:
                    lit = np.asarray(visibility(light, p[sel], to_light, dist), dtype=bool).reshape(-1)
                    certain = np.ones_like(lit)
                near = near | ~certain
                keep_low = (lit & certain)[:, None]
                keep_high = (lit | ~certain)[:, None]
                d_lo, s_lo = np.where(keep_low, d_lo, 0.0), np.where(keep_low, s_lo, 0.0)
                d_hi, s_hi = np.where(keep_high, d_hi, 0.0), np.where(keep_high, s_hi, 0.0)
            threshold[sel] |= near
            with np.errstate(over="ignore", invalid="ignore"):
                low[sel, 1] += d_lo
                high[sel, 1] += d_hi
                low[sel, 2] += s_lo
                high[sel, 2] += s_hi
        # A point with no normal (degenerate geometry) gets the ambient term only, in every backend.
        no_normal = ~(length[sel] > 0)
        if no_normal.any():
            rows = np.flatnonzero(sel)[no_normal]
            value[rows, 1:] = low[rows, 1:] = high[rows, 1:] = 0.0
            threshold[rows] = False
    lights = max(1, len(scene.lights))
    out_u = UNIT_ROUNDOFF[precision.output_type]
    # Stored in the output type: rounded, and below its smallest normal number possibly flushed to 0.
    out_tiny = float(np.finfo(np.dtype(precision.output_type)).tiny)
    with np.errstate(over="ignore", invalid="ignore"):
        low = np.maximum(low * (1 - lights * u) * (1 - out_u) - out_tiny, 0.0)
        high = np.where(high > 0, high * (1 + lights * u) * (1 + out_u) + out_tiny, 0.0)
    low = np.minimum(np.nan_to_num(low, nan=0.0), value)
    high = np.maximum(np.nan_to_num(high, nan=np.inf), value)
    return TermBounds(value, low, high, threshold)


def local_specular_bounds(wi: np.ndarray, wo: np.ndarray, exponent: float, precision: Precision = MITSUBA, *,
                          model: str = "phong"):
    """A BSDF's specular factor in its local frame (N = +z), for given directions: cosⁿα, cosα = mirror(wo)·wi
    (``model = "phong"``) or cosⁿβ, cosβ = N·unit(wi + wo) (``"blinn-phong"``).

    ``wi`` (to the viewer) and ``wo`` (to the light), (N, 3), are the directions the BSDF is called with, exactly
    (e.g. float32 numbers), not necessarily of unit length: the oracle (:func:`harness.shading.specular_power`
    of the same vectors) and the BSDF then evaluate the same h = |mirror(wo) − wi|²/2, and only the BSDF's
    arithmetic counts: the subtraction per component (COMBINE_ULPS·u of |mirror(wo)| + |wi|), the square, log1p
    and exp. 0 where wo is below the horizon (wo.z <= 0), with the horizon a threshold.

    Returns
    -------
    tuple
        (low, high, threshold): (N,) arrays and the (N,) mask of points at a threshold of the model.
    """
    wi, wo = np.asarray(wi, dtype=np.float64), np.asarray(wo, dtype=np.float64)
    u = precision.u
    lit = wo[:, 2] > 0  # the horizon test compares an exact input with 0: no rounding
    h, error, undefined = kernel_for("the error model", LOCAL_SPECULAR_GAPS, model)(wi, wo, u)
    h_low, h_high = _square_half_interval(h, error, u)
    tiny = _tiny(precision)
    low, high = power_interval(h_low, h_high, exponent, u, tiny=tiny)
    threshold = ((exponent < 1) & lit & (h_low < 1) & (h_high >= 1)) | (lit & undefined)
    return np.where(lit, low, 0.0), np.where(lit, high, 0.0), threshold


#: A float32 ray–surface intersection: the ray's origin and direction (the sensor's transform) and the hit
#: distance (the shape's test) are each rounded at the magnitude of the eye and of the point, a few times over,
#: and o + t·d once more.
HIT_ULPS = 16.0


def hit_point_error(p_world: np.ndarray, n_world: np.ndarray, eye, precision: Precision = MITSUBA) -> np.ndarray:
    """(N,) how far two correct intersections of the same pixel ray with the same surface may lie apart.

    HIT_ULPS·u·(|p| + |eye|) across the ray, which along the surface is 1/|cos| of that (cos: between the ray
    and the normal; a grazing ray's hit slides far along the surface).
    """
    p = np.asarray(p_world, dtype=np.float64).reshape(-1, 3)
    n = np.asarray(n_world, dtype=np.float64).reshape(-1, 3)
    to_eye = np.asarray(eye, dtype=np.float64) - p
    across = HIT_ULPS * precision.u * (_norm(p) + float(np.linalg.norm(eye)))
    with np.errstate(invalid="ignore", divide="ignore"):
        cos = np.abs(np.einsum("ij,ij->i", n, to_eye)) / (_norm(n) * _norm(to_eye))
    return across / np.maximum(np.nan_to_num(cos), across)


def terms_of(terms: ShadingTerms) -> np.ndarray:
    """A :class:`ShadingTerms` as the (N, 3, 3) [point, term, channel] array the bounds use."""
    return np.stack([terms.ambient, terms.diffuse, terms.specular], axis=-2)


def claimed_accuracy(precision: str = "float32", exponent: float = 1.0) -> float:
    """The model's error bound at the centre of a highlight of exponent n, as a fraction of its peak.

    A single bright point seen and lit head-on from distance 1 (the error sources of a typical probe); the
    largest over the highlight's profile. Used to say up to which n a precision is accurate.
    """
    scene = _highlight_probe(exponent)
    offsets = np.linspace(0.0, min(0.5, 6.0 / math.sqrt(max(exponent, 1.0))), 257)
    points = np.stack([offsets, np.zeros_like(offsets), np.zeros_like(offsets)], axis=1)
    bounds = term_bounds(scene, points, np.tile([0.0, 0.0, 1.0], (len(points), 1)), np.zeros(len(points), int),
                         Precision(precision))
    return float(bounds.width[:, 2, 0].max())


def accurate_up_to(precision: str = "float32") -> float:
    """The largest exponent n (a power of 10^(1/4)) whose highlight the model still calls accurate."""
    best = 0.0
    for exponent in 10.0 ** np.arange(0.0, 40.25, 0.25):
        if claimed_accuracy(precision, float(exponent)) > ACCURATE_FRACTION:
            break
        best = float(exponent)
    return best


def _highlight_probe(exponent: float) -> m.Scene:
    camera = m.Camera(origin=(0.0, 0.0, 1.0), target=(0.0, 0.0, 0.0), up=(0.0, 1.0, 0.0), fov=40.0, width=4,
                      height=4)
    material = m.Material("m", ka=(0.0,) * 3, kd=(0.0,) * 3, ks=(1.0,) * 3, n=exponent)
    light = m.DirectionalLight(intensity=(1.0,) * 3, shadows=False, direction=(0.0, 0.0, -1.0))
    plane = m.Rectangle(name="plane", material="m", smooth=True, index=0, normal=(0.0, 0.0, 1.0))
    return m.Scene("highlight", "highlight", camera, (0.0,) * 3, {"m": material}, (plane,), (light,))
