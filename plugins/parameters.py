"""Parameter storage that ``mi.traverse`` can update in place, in every variant, and the variant-dependent types
the plugins hand to Mitsuba.

``mi.traverse`` only updates Dr.Jit/Mitsuba objects: scalar variants store floats as ``drjit.scalar.Array1f``
rather than Python floats. Pure Python at import time (Mitsuba and Dr.Jit are imported inside the functions).
"""

from __future__ import annotations

from collections.abc import Sequence


def float_parameter(value: float):
    """Store a float so that ``mi.traverse`` can update it: ``mi.Float`` (JIT) or ``Array1f`` (scalar)."""
    import drjit as dr
    import mitsuba as mi

    return mi.Float(value) if dr.is_jit_v(mi.Float) else dr.scalar.Array1f(value)


def float_value(parameter):
    """The value of a :func:`float_parameter`, usable in arithmetic with the variant's types."""
    import drjit as dr
    import mitsuba as mi

    return parameter if dr.is_jit_v(mi.Float) else parameter[0]


def scalars(value) -> list[float]:
    """The components of a single stored parameter (float, colour, point) as Python floats."""
    import numpy as np

    return np.asarray(value, dtype=np.float64).ravel().tolist()


def spectrum(rgb: Sequence[float]):
    """An RGB triple as ``mi.UnpolarizedSpectrum``: itself in RGB variants, its luminance in mono."""
    import mitsuba as mi

    if mi.is_monochromatic:
        return mi.UnpolarizedSpectrum(mi.luminance(mi.ScalarColor3f(*rgb))[0])
    return mi.UnpolarizedSpectrum(*rgb)


def as_color3(value):
    """A ``mi.UnpolarizedSpectrum`` as ``mi.Color3f`` (mono values are repeated in all three channels)."""
    import mitsuba as mi

    if mi.is_monochromatic:
        return mi.Color3f(value[0])
    return mi.Color3f(value)


def make_opaque(*values) -> None:
    """Turn JIT parameters into device variables so that changing them does not recompile kernels."""
    import drjit as dr
    import mitsuba as mi

    if dr.is_jit_v(mi.Float):
        dr.make_opaque(*values)


def emitter_pointer(emitter):
    """What a ``DirectionSample3f.emitter`` field holds: ``mi.EmitterPtr`` (JIT) or the emitter (scalar)."""
    import drjit as dr
    import mitsuba as mi

    return mi.EmitterPtr(emitter) if dr.is_jit_v(mi.Float) else emitter
