"""Dr.Jit numerics that stay accurate in float32: ``log1p`` and ``expm1`` without cancellation, ``cos^n`` from
``1 - cos`` for any ``n``, and a 3-vector's length without overflow or underflow.

Pure Python at import time (Dr.Jit is imported inside the functions).
"""

from __future__ import annotations

import math


def log1p(x):
    """``log(1 + x)`` without cancellation for small ``x`` (Dr.Jit has no ``log1p``).

    Goldberg's trick: with ``u = 1 + x`` rounded, ``log(u) * x / (u - 1)`` is accurate to a few ulps
    because the rounding error of ``u`` cancels between the two factors. Scalar variants compute in
    Python floats, where :func:`math.log1p` exists.
    """
    import drjit as dr

    if isinstance(x, float | int):
        return math.log1p(x)
    u = 1 + x
    return dr.select(u == 1, x, dr.log(u) * (x / (u - 1)))


def expm1(x):
    """``exp(x) - 1`` without cancellation for small ``x`` (Kahan's trick, valid for ``x <= 0``)."""
    import drjit as dr

    if isinstance(x, float | int):
        return math.expm1(x)
    u = dr.exp(x)
    return dr.select(u == 1, x, dr.select(u == 0, -1, (u - 1) * (x / dr.log(u))))


def norm(v):
    """``|v|`` of a 3-vector without overflow or underflow: scaled by its largest component first.

    ``dr.norm`` squares the components, so in float32 a light 2e19 away gets an infinite distance and one
    1e-20 away a zero (or subnormal) one, and both lose their direction.
    """
    import drjit as dr

    # select, not dr.maximum: LLVM (23, as karellen-llvm-core ships it) aborts with "Cannot select: fmaximum"
    # on the vectorized chain of two dr.maximum for some image widths.
    x, y, z = dr.abs(v.x), dr.abs(v.y), dr.abs(v.z)
    big = dr.select(x > y, x, y)
    big = dr.select(big > z, big, z)
    return big * dr.norm(v * dr.rcp(dr.select(big > 0, big, 1)))


def cos_power(one_minus_cos, exponent):
    """``cos^exponent`` of an angle given ``1 - cos`` (computed without cancellation by the caller).

    Returns ``exp(exponent * log1p(-(1 - cos)))`` where ``1 - cos < 1`` (the cosine is positive),
    else 0. Never raises a negative base to a power, stays finite for huge exponents, and gives
    exactly 1 for ``exponent = 0`` wherever the cosine is positive.

    Parameters
    ----------
    one_minus_cos : mi.Float
        ``1 - cos``, e.g. ``|a - b|^2 / 2`` for unit vectors ``a`` and ``b``.
    exponent : mi.Float or float
        Exponent ``>= 0``.
    """
    import drjit as dr

    positive = one_minus_cos < 1
    safe = dr.select(positive, one_minus_cos, 0)  # keeps the unused lanes (and their gradients) finite
    return dr.select(positive, dr.exp(exponent * log1p(-safe)), 0)
