"""How a backend's terms are judged against the float64 oracle: the error model's intervals, the bound, the verdict.

Every value must lie in the interval that :mod:`harness.shading.error_model` derives for its precision at its
inputs (:func:`harness.shading.error_model.term_bounds`), which follows the conditioning of each term: narrow
where the model is well conditioned, as wide as the model allows at its decision thresholds (cosθ = 0, the spot
cone's edge, cosα = 0 for n < 1, a light at the point) and where the precision cannot aim (cosⁿα of huge n).

Points whose interval is narrower than ``ACCURATE_FRACTION`` of the case's *scale* (the largest
:func:`upper_bound` at the compared points) are *accurate*. The others are held to their interval only, and
counted in two columns of their own: *at a threshold* (within rounding of one of the model's decisions, where
any precision may land on either side) and *beyond precision* (the model is continuous there, but the
backend's precision cannot pin the value down: cosⁿα of huge n, points far from the origin). A row with a point
beyond precision passes as "bounded only", never as accurate: accuracy is claimed only where it is true.

Bound (:func:`upper_bound`): per term, ka·Ia, Σ Ip·att·kd and Σ Ip·att·ks (cosθ, cosⁿα and the spot factor are
at most 1; att without the cone). No term may be negative or exceed it.

Non-finite values: NaN is never acceptable; ±inf only where the oracle's value exceeds the largest number of
the backend's output type (a float32 term above 3.4e38 rounds to inf, correctly). One exception, an interface
limit: Mitsuba's emitters return Ip·att in float32 before the BSDF scales it, so where Ip·att alone exceeds
3.4e38 a positive term is inf even if it would fit (:func:`arriving_overflows`); the rasterizer multiplies the
small factors first and has no such limit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from harness.scene import model as m
from harness.shading.error_model import ACCURATE_FRACTION, OUTPUT_MAX, UNIT_ROUNDOFF, TermBounds


def _attenuation(light: m.Light, dist: np.ndarray) -> np.ndarray:
    if isinstance(light, m.DirectionalLight):
        return np.ones_like(dist)
    c0, c1, c2 = light.attenuation
    with np.errstate(divide="ignore"):
        return 1.0 / (c0 + c1 * dist + c2 * dist * dist)


def _arriving(scene: m.Scene, p: np.ndarray) -> np.ndarray:
    """(L, N, 3): Ip·att of every light at every point, without the cone."""
    out = np.zeros((len(scene.lights), len(p), 3))
    for k, light in enumerate(scene.lights):
        dist = (np.full(len(p), np.inf) if isinstance(light, m.DirectionalLight)
                else np.linalg.norm(np.asarray(light.position) - p, axis=1))
        with np.errstate(over="ignore"):
            out[k] = _attenuation(light, dist)[:, None] * np.asarray(light.intensity)
    return out


def upper_bound(scene: m.Scene, p_world: np.ndarray, object_index: np.ndarray) -> np.ndarray:
    """(N, 3, 3) per-term bounds: ka·Ia, Σ Ip·att·kd, Σ Ip·att·ks (attenuation without the cone)."""
    p = np.asarray(p_world, dtype=np.float64)
    mats = [scene.material_of(scene.objects[i]) for i in np.asarray(object_index)]
    ka, kd, ks = (np.array([getattr(mat, k) for mat in mats]).reshape(-1, 3) for k in ("ka", "kd", "ks"))
    arriving = _arriving(scene, p).sum(axis=0)
    with np.errstate(invalid="ignore", over="ignore"):  # inf × 0 where a light sits on a point: no bound
        bound = np.stack([ka * np.asarray(scene.ambient), arriving * kd, arriving * ks], axis=1)
    return np.where(np.isnan(bound), np.inf, bound)


def arriving_overflows(scene: m.Scene, p_world: np.ndarray) -> np.ndarray:
    """(N, 3, 3) bool: diffuse and specular entries where some light's Ip·att exceeds float32 (module docstring)."""
    over = (_arriving(scene, np.asarray(p_world, dtype=np.float64)) > OUTPUT_MAX["float32"]).any(axis=0)
    return np.stack([np.zeros_like(over), over, over], axis=1)


@dataclass(frozen=True)
class Verdict:
    """The outcome of one backend on one case.

    ``max_error`` is the largest |value − oracle| at the accurate points as a fraction of the scale (None when
    no point is accurate); ``tolerance`` the largest such error the intervals allow there; ``usage`` the largest
    error / allowed ratio there, on the side of the error (how much of its allowance a backend uses: below 1,
    and not far below, for a bound that is both sound and tight). ``finite``: no NaN, and inf exactly where the
    oracle exceeds the output range (or where ``inf_allowed``); ``within``: every finite value in its interval
    and in [0, bound];
    ``accurate``, ``at_threshold``, ``beyond_precision``: how many points are accurate in every term, and how
    many of the others lie at a threshold of the model or beyond what the precision can resolve (module
    docstring).
    """

    max_error: float | None
    tolerance: float | None
    usage: float | None
    finite: bool
    within: bool
    points: int
    accurate: int
    at_threshold: int
    beyond_precision: int

    @property
    def passed(self) -> bool:
        return self.finite and self.within

    @property
    def kind(self) -> str:
        """``accurate``, ``bounded only`` (passed, with points beyond the precision) or ``FAIL``."""
        if not self.passed:
            return "FAIL"
        return "bounded only" if self.beyond_precision or not self.accurate else "accurate"


def judge(values: np.ndarray, bounds: TermBounds, bound: np.ndarray, *, output: str,
          inf_allowed: np.ndarray | None = None) -> Verdict:
    """Judge a backend's terms ``values`` (N, 3, 3) against the error model's ``bounds`` at the same points.

    ``bound`` (N, 3, 3) is :func:`upper_bound` there, ``output`` ("float32"/"float64") the type the values were
    stored in, ``inf_allowed`` (N, 3, 3) where a positive term may also be inf (Mitsuba: :func:`arriving_overflows`).
    """
    values = np.asarray(values, dtype=np.float64)
    expected = bounds.value
    overflow = np.abs(expected) > OUTPUT_MAX[output]
    allowed = overflow if inf_allowed is None else overflow | (inf_allowed & (expected > 0))
    infinite = np.isinf(values)
    finite = not np.isnan(values).any() and bool(np.all(infinite[overflow])) and bool(np.all(allowed[infinite]))
    ok = np.isfinite(values)
    # The bound is exact arithmetic's: a few roundings above it, and the output's underflow, are allowed.
    floor = float(np.finfo(np.dtype(output)).tiny)
    compared = ~overflow & ok
    with np.errstate(invalid="ignore", over="ignore"):
        in_bound = (values >= 0) & (values <= bound * (1 + 4 * UNIT_ROUNDOFF[output]) + floor)
    within = bool(np.all(~compared | (bounds.contains(values) & in_bound)))
    finite_bound = bound[np.isfinite(bound) & ~overflow]
    scale = float(finite_bound.max(initial=0.0))
    accurate_terms = bounds.accurate(scale) | ~compared
    accurate_points = accurate_terms.all(axis=(1, 2)) & compared.any(axis=(1, 2))
    max_error = tolerance = usage = None
    sel = compared & accurate_points[:, None, None]
    if sel.any():
        error = np.abs(values - expected)[sel]
        reach = np.maximum(bounds.high - expected, expected - bounds.low)[sel]
        norm = scale if scale > 0 else 1.0
        max_error, tolerance = float(error.max() / norm), float(reach.max() / norm)
        # An interval reaching down to 0 allows a flush to 0 (or a threshold's other side): by design all of
        # its allowance. The share used is taken over the values held to a relative precision.
        side = np.where(values >= expected, bounds.high - expected, expected - bounds.low)[sel]
        held = bounds.low[sel] > 0
        usage = float((error / np.where(side > 0, side, np.inf))[held].max(initial=0.0))
    accurate = int(accurate_points.sum())
    threshold = np.zeros(len(values), dtype=bool) if bounds.threshold is None else bounds.threshold
    at_threshold = int((~accurate_points & threshold).sum())
    return Verdict(max_error, tolerance, usage, finite, within, len(values), accurate, at_threshold,
                   len(values) - accurate - at_threshold)


__all__ = ["ACCURATE_FRACTION", "Verdict", "arriving_overflows", "judge", "upper_bound"]
