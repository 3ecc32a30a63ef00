"""cosⁿα in float32, before and after: the naive ``pow(R·V, n)`` against ``exp(n·log1p(−|R−V|²/2))``.

Near α = 0, R·V rounds to a float32 within half an ulp (3e-8) of its value, and pow turns that absolute
error into a relative error of n·3e-8 in cosⁿα: 2.3 % for cos(1e-3)^1e6, and above 1 (the model's bound)
where R = V. For unit vectors, 1 − cosα = |R − V|²/2 exactly; in float32 the components of R − V carry a
relative rounding of u each (none when α is small: Sterbenz), so the stable form only rounds
h = |R − V|²/2 relatively, then log1p and exp: its bound (:func:`stable_bound`) is the error model's
(:func:`harness.shading.error_model.power_interval`) for h known to (2 + DOT_ULPS)·u relative — about
u·(few + n·h), whatever n.

Both are measured against the oracle's float64 :func:`harness.shading.specular_power` *on the same float32
vectors*, so the tables show the error of each formula, not the rounding of the inputs.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from harness.shading import specular_power
from harness.shading.error_model import DOT_ULPS, UNIT_ROUNDOFF, power_interval

#: float32 unit roundoff (half the spacing of float32 numbers just above 1).
EPS32 = UNIT_ROUNDOFF["float32"]
#: Where cosⁿα is below this it is (numerically) 0 and a relative error means nothing.
NEGLIGIBLE = 1e-30

EXPONENTS = (1.0, 1e2, 1e4, 1e6, 1e8)
ANGLES = (0.0, 1e-4, 1e-3, 1e-2)


def vector_pairs(alpha: float, count: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """``count`` pairs of float32 unit vectors (R, V) at angle ``alpha`` in random orientations."""
    rng = np.random.default_rng(seed)
    v = rng.normal(size=(count, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    w = np.cross(v, rng.normal(size=(count, 3)))  # a unit vector perpendicular to v
    w /= np.linalg.norm(w, axis=1, keepdims=True)
    r = np.cos(alpha) * v + np.sin(alpha) * w
    return r.astype(np.float32), v.astype(np.float32)


def naive_float32(r: np.ndarray, v: np.ndarray, n: float) -> np.ndarray:
    """``pow(R·V, n)`` in float32 where R·V > 0, else 0 (the textbook formula)."""
    cos_alpha = np.einsum("ij,ij->i", r, v, dtype=np.float32)
    with np.errstate(over="ignore"):
        return np.where(cos_alpha > 0, np.power(np.maximum(cos_alpha, np.float32(0)), np.float32(n)),
                        np.float32(0))


def stable_float32(r: np.ndarray, v: np.ndarray, n: float) -> np.ndarray:
    """``exp(n·log1p(−|R−V|²/2))`` in float32 where |R−V|²/2 < 1, else 0 (what the plugins and kernels do)."""
    d = r - v
    h = np.float32(0.5) * np.einsum("ij,ij->i", d, d, dtype=np.float32)
    lobe = h < 1
    with np.errstate(divide="ignore"):
        value = np.exp(np.float32(n) * np.log1p(-np.where(lobe, h, np.float32(0))))
    return np.where(lobe, value, np.float32(0))


def stable_bound(h: np.ndarray, n: float) -> np.ndarray:
    """The stable form's relative error bound at 1 − cosα = h (module docstring), from the error model."""
    h = np.asarray(h, dtype=np.float64)
    u = EPS32 + UNIT_ROUNDOFF["float64"]  # the reference is float64 too
    spread = (2 + DOT_ULPS) * u * h
    low, high = power_interval(h - spread, h + spread, n, u)
    value = np.exp(n * np.log1p(-h))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(value > 0, np.maximum(1 - low / value, high / value - 1), 0.0)


@dataclass(frozen=True)
class CosPowerRow:
    """One (n, α) cell: the largest relative error of each formula over random orientations.

    ``*_max_value`` is the largest value returned, which must not exceed 1 (cosⁿα <= 1); errors are None
    where cosⁿα is negligible (below :data:`NEGLIGIBLE`) for every orientation.
    """

    n: float
    alpha: float
    exact: float
    naive_error: float | None
    stable_error: float | None
    stable_bound: float
    naive_max_value: float
    stable_max_value: float

    @property
    def passed(self) -> bool:
        """The stable form is within its bound and never above 1."""
        within = self.stable_error is None or self.stable_error <= self.stable_bound
        return within and self.stable_max_value <= 1.0

    def to_dict(self) -> dict:
        return {**asdict(self), "passed": self.passed}


def cos_power_row(n: float, alpha: float, count: int = 512, seed: int = 0) -> CosPowerRow:
    """Measure both float32 formulas at exponent ``n`` and angle ``alpha`` over ``count`` orientations."""
    r, v = vector_pairs(alpha, count, seed)
    r64, v64 = r.astype(np.float64), v.astype(np.float64)
    # The oracle normalises nothing: give it the float32 vectors exactly as the float32 formulas see them.
    reference = specular_power(r64, v64, n)
    h = 0.5 * np.einsum("ij,ij->i", r64 - v64, r64 - v64)
    keep = reference > NEGLIGIBLE
    naive, stable = naive_float32(r, v, n).astype(np.float64), stable_float32(r, v, n).astype(np.float64)

    def worst(values):
        return float((np.abs(values - reference)[keep] / reference[keep]).max()) if keep.any() else None

    return CosPowerRow(n=n, alpha=alpha, exact=float(np.cos(alpha) ** n), naive_error=worst(naive),
                       stable_error=worst(stable), stable_bound=float(stable_bound(h[keep], n).max(initial=0.0)),
                       naive_max_value=float(naive.max()), stable_max_value=float(stable.max()))


def cos_power_table(exponents=EXPONENTS, angles=ANGLES, count: int = 512) -> list[CosPowerRow]:
    """Every (n, α) of ``exponents`` × ``angles``."""
    return [cos_power_row(n, alpha, count) for n in exponents for alpha in angles]


def issue_example(alpha: float = 1e-3, n: float = 1e6) -> dict[str, float]:
    """cos(α)ⁿ three ways for R = (sin α, 0, cos α), V = (0, 0, 1) rounded to float32.

    ``exact`` is float64 cos(α)ⁿ of the intended α; ``naive_float32``: float32(cos α)ⁿ in float32;
    ``stable_float32``: the stable form in float32 on the rounded vectors.
    """
    r = np.array([[np.sin(alpha), 0.0, np.cos(alpha)]], dtype=np.float32)
    v = np.array([[0.0, 0.0, 1.0]], dtype=np.float32)
    return {"alpha": alpha, "n": n, "exact": float(np.cos(alpha) ** n),
            "naive_float32": float(naive_float32(r, v, n)[0]), "stable_float32": float(stable_float32(r, v, n)[0])}
