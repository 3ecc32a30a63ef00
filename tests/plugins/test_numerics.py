"""The float32 helpers behind ``cos^n``: accurate where the naive formulas cancel or overflow."""

from __future__ import annotations

import mitsuba as mi
import numpy as np

from harness.plugins.numerics import cos_power, expm1, log1p
from harness.shading import error_model as E

U32 = E.UNIT_ROUNDOFF["float32"]


def evaluate(function, x: np.ndarray, *args) -> np.ndarray:
    return np.asarray(function(mi.Float(x.astype(np.float32)), *args), dtype=np.float64)


def test_log1p_is_accurate_for_tiny_and_large_arguments(jit_variant):
    x = -np.concatenate([np.geomspace(1e-12, 0.999, 500), [0.0]]).astype(np.float32).astype(np.float64)
    # as many float32 ulps of the result as the error model allows it; the naive log(1 + x) loses everything
    # below x ~ 6e-8
    np.testing.assert_allclose(evaluate(log1p, x), np.log1p(x), rtol=E.LOG1P_ULPS * U32, atol=0)


def test_expm1_is_accurate_for_tiny_and_large_arguments(jit_variant):
    x = -np.concatenate([np.geomspace(1e-12, 80, 500), [0.0]]).astype(np.float32).astype(np.float64)
    # Kahan's trick has the structure of Goldberg's log1p (a log, a product, a quotient): the same few ulps
    np.testing.assert_allclose(evaluate(expm1, x), np.expm1(x), rtol=E.LOG1P_ULPS * U32, atol=0)
    np.testing.assert_array_equal(evaluate(expm1, np.array([-np.inf])), -1.0)


def test_cos_power_matches_float64_and_never_produces_nan(jit_variant):
    one_minus_cos = np.concatenate([np.geomspace(1e-10, 0.999, 300), [0.0, 1.0, 1.5, 2.0]])
    one_minus_cos = one_minus_cos.astype(np.float32).astype(np.float64)
    for exponent in (0.0, 1.0, 7.5, 1e3, 1e6):
        values = evaluate(cos_power, one_minus_cos, exponent)
        positive = one_minus_cos < 1
        expected = np.where(positive, np.exp(exponent * np.log1p(-np.where(positive, one_minus_cos, 0))), 0.0)
        assert np.isfinite(values).all()
        # The inputs are exact float32 numbers: only the evaluation's error counts (the error model's cosⁿα
        # for h known exactly, and its float32 flush of values below the smallest normal).
        low, high = E.power_interval(one_minus_cos, one_minus_cos, exponent, U32 + E.UNIT_ROUNDOFF["float64"],
                                     tiny=float(np.finfo(np.float32).tiny))
        assert np.all((low <= values) & (values <= high)), exponent
        assert np.all((low <= expected) & (expected <= high))  # the float64 closed form too
    np.testing.assert_array_equal(evaluate(cos_power, np.array([0.5, 1.0]), 0.0), [1.0, 0.0])


def test_helpers_accept_python_floats_in_scalar_variants(scalar_variant):
    """Scalar variants compute in Python floats, where the JIT formulas would divide 0 by 0."""
    assert log1p(0.0) == 0.0 and expm1(0.0) == 0.0
    assert log1p(-1e-12) == np.log1p(-1e-12) and expm1(-1e-12) == np.expm1(-1e-12)
    assert cos_power(0.0, 5.0) == 1.0 and cos_power(1.0, 0.0) == 0.0
    np.testing.assert_allclose(cos_power(0.25, 3.0), 0.75**3, rtol=1e-15)
