"""What the plugins share: loading with readable errors, property validation, parameter storage that
``mi.traverse`` can update in every variant, the numerics of ``cos^n`` and the spot cone's edge (the vocabulary
is :mod:`harness.registry`'s). Pure Python at import time (Mitsuba and Dr.Jit are imported inside the
functions), so that the harness can use the cone's edge without loading Mitsuba.
"""

from __future__ import annotations

import math
import re
from collections.abc import Callable, Iterable, Sequence

_PLUGIN_ERROR = re.compile(r"^ValueError: (phong\w*: .*)$", re.MULTILINE)
# The last line of the traceback text of a constructor that Ctrl-C (or the CLI's SIGTERM handler) stopped.
_INTERRUPTED = re.compile(r"^KeyboardInterrupt(: .*)?$", re.MULTILINE)
_DICT_NODE = re.compile(r'At dictionary node "([^"]*)"')


def load_dict(scene: dict, **kwargs):
    """``mi.load_dict``, re-raising our plugins' parameter errors as ``ValueError``.

    Mitsuba turns an exception raised in a Python plugin's constructor into a ``RuntimeError`` whose
    text holds the traceback; this finds our plugin's message in it and raises that.

    Raises
    ------
    ValueError
        ``"<plugin>: <problem> (scene node '<path>')"`` when one of our plugins rejected a parameter.
    KeyboardInterrupt
        When Ctrl-C stopped a plugin's constructor.
    RuntimeError
        Any other loading error, unchanged.
    """
    import mitsuba as mi

    try:
        return mi.load_dict(scene, **kwargs)
    except RuntimeError as error:
        text = str(error)
        if _INTERRUPTED.search(text):
            raise KeyboardInterrupt from None
        found = _PLUGIN_ERROR.search(text)
        if found is None:
            raise
        node = _DICT_NODE.search(text)
        where = f" (scene node {node.group(1)!r})" if node else ""
        raise ValueError(found.group(1) + where) from error


def per_variant(define: Callable[[], type]) -> Callable[[], type]:
    """``plugin_class()`` for a plugin module: ``define()``'s class for the active variant, built once per
    variant (the class derives from that variant's ``mi.BSDF`` / ``mi.Emitter`` / ``mi.SamplingIntegrator``)."""
    classes: dict[str, type] = {}

    def plugin_class() -> type:
        import mitsuba as mi

        variant = mi.variant()
        if variant not in classes:
            classes[variant] = define()
        return classes[variant]

    return plugin_class


# --------------------------------------------------------------------------------------------------
# Property validation


class PropertyReader:
    """Read a plugin's ``mi.Properties`` with type and range checks.

    Construction rejects any key not in ``known``; each accessor checks one key and returns plain
    Python values (validation happens once, in float64, before anything reaches Dr.Jit).

    Parameters
    ----------
    plugin : str
        Plugin name used in error messages.
    props : mitsuba.Properties
        The properties Mitsuba passed to the plugin's constructor.
    known : iterable of str
        Every parameter the plugin accepts.

    Raises
    ------
    ValueError
        On an unknown key.
    """

    def __init__(self, plugin: str, props, known: Iterable[str]):
        self.plugin = plugin
        self.props = props
        known = tuple(known)
        for key in props.keys():
            if key not in known:
                raise ValueError(f"{plugin}: unknown parameter {key!r}; valid parameters are "
                                 f"{', '.join(known)}")

    def _type_error(self, name: str, expected: str):
        value = self.props.get(name)
        return ValueError(f"{self.plugin}: parameter {name!r} must be {expected}, got {value!r}")

    def number(self, name: str, default: float, *, low: float = -math.inf, high: float = math.inf,
               low_exclusive: bool = False) -> float:
        """A finite float in ``[low, high]`` (``(low, high]`` if ``low_exclusive``); integers are accepted."""
        if name not in self.props:
            return float(default)
        if self.props.type(name) not in (self.props.Type.Float, self.props.Type.Integer):
            raise self._type_error(name, "a number")
        return check_range(self.plugin, name, float(self.props.get(name)), low=low, high=high,
                           low_exclusive=low_exclusive)

    def integer(self, name: str, default: int, *, low: int) -> int:
        """An integer ``>= low``."""
        if name not in self.props:
            return default
        if self.props.type(name) is not self.props.Type.Integer:
            raise self._type_error(name, "an integer")
        value = int(self.props.get(name))
        if value < low:
            raise ValueError(f"{self.plugin}: parameter {name!r} must be an integer >= {low}, got {value}")
        return value

    def boolean(self, name: str, default: bool) -> bool:
        """A boolean."""
        if name not in self.props:
            return default
        if self.props.type(name) is not self.props.Type.Bool:
            raise self._type_error(name, "a boolean")
        return bool(self.props.get(name))

    def choice(self, name: str, default: str, choices: Sequence[str]) -> str:
        """One string out of ``choices``."""
        if name not in self.props:
            return default
        value = self.props.get(name)
        if self.props.type(name) is not self.props.Type.String or value not in choices:
            raise self._type_error(name, "one of " + ", ".join(repr(c) for c in choices))
        return value

    def color(self, name: str, default: Sequence[float]) -> tuple[float, float, float]:
        """An RGB triple with finite components ``>= 0``; a single number means grey."""
        if name not in self.props:
            return tuple(float(c) for c in default)
        kind = self.props.type(name)
        if kind in (self.props.Type.Float, self.props.Type.Integer):
            rgb = (float(self.props.get(name)),) * 3
        elif kind in (self.props.Type.Color, self.props.Type.Vector):
            rgb = tuple(float(c) for c in self.props.get(name))
        else:
            raise self._type_error(name, "an RGB colour (3 numbers, or {'type': 'rgb', ...}) or a number")
        return check_color(self.plugin, name, rgb)

    def vector(self, name: str, default: Sequence[float]) -> tuple[float, float, float]:
        """Three finite numbers (a point, a direction or coefficients)."""
        if name not in self.props:
            return tuple(float(c) for c in default)
        if self.props.type(name) not in (self.props.Type.Vector, self.props.Type.Color):
            raise self._type_error(name, "a list of 3 numbers")
        values = tuple(float(c) for c in self.props.get(name))
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"{self.plugin}: parameter {name!r} must be 3 finite numbers, got {values}")
        return values


def check_range(plugin: str, name: str, value: float, *, low: float = -math.inf, high: float = math.inf,
                low_exclusive: bool = False) -> float:
    """Return ``value`` if it is finite and in ``[low, high]`` (``(low, high]`` if ``low_exclusive``).

    Raises
    ------
    ValueError
        Naming the plugin, the parameter and the allowed range.
    """
    above_low = value > low if low_exclusive else value >= low
    if not (math.isfinite(value) and above_low and value <= high):
        low_text = f"> {low:g}" if low_exclusive else f">= {low:g}"
        bounds = {(False, False): "", (True, False): f" {low_text}", (False, True): f" <= {high:g}",
                  (True, True): f" {low_text} and <= {high:g}"}[(math.isfinite(low), math.isfinite(high))]
        raise ValueError(f"{plugin}: parameter {name!r} must be a finite number{bounds}, got {value}")
    return value


def check_color(plugin: str, name: str, rgb: Sequence[float]) -> tuple[float, ...]:
    """Return ``rgb`` if every component is finite and ``>= 0``, else raise ``ValueError``."""
    rgb = tuple(float(c) for c in rgb)
    if not all(math.isfinite(c) and c >= 0 for c in rgb):
        raise ValueError(f"{plugin}: parameter {name!r} must have finite components >= 0, got {rgb}")
    return rgb


def check_direction(plugin: str, name: str, vector: Sequence[float]) -> tuple[float, float, float]:
    """Normalize a direction in float64; raise ``ValueError`` for a zero-length or non-finite one."""
    length = math.sqrt(sum(c * c for c in vector))
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"{plugin}: parameter {name!r} must be a non-zero finite direction, got "
                         f"{tuple(vector)}")
    return tuple(c / length for c in vector)


# --------------------------------------------------------------------------------------------------
# Parameter storage
#
# ``mi.traverse`` updates a Python plugin's parameters in place, which only works for Dr.Jit/Mitsuba
# objects: scalar variants store floats as ``drjit.scalar.Array1f`` rather than Python floats.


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


# --------------------------------------------------------------------------------------------------
# Numerics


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


def cone_edge(cutoff: float) -> float:
    """``1 - cos(cutoff)`` for a cone half-angle in degrees, exact at 0, 90 and 180 degrees.

    The one definition of the spot cone's edge, shared by the plugin, the float64 oracle and the rasterizer
    (a point is inside when ``1 - cos(psi) = |axis + to_light|^2 / 2 <= cone_edge(cutoff)``, so that
    ``psi = cutoff`` is inside in every backend). ``2 sin^2(cutoff / 2)`` below 90 degrees (no cancellation
    for narrow cones), ``1 + sin(cutoff - 90)`` from 90 on: ``radians(90)`` is below pi/2, so
    ``2 sin^2(radians(45)) = 1 - 2e-16`` would put points exactly 90 degrees off the axis outside a 90-degree
    cone in float64 arithmetic (scalar variants evaluate Python plugins in float64).
    """
    if cutoff < 90.0:
        return 2.0 * math.sin(math.radians(cutoff) / 2) ** 2
    return 1.0 + math.sin(math.radians(cutoff - 90.0))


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
