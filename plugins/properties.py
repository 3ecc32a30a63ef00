"""Reading a plugin's ``mi.Properties``: unknown keys rejected, every value type- and range-checked in float64.

The checks also re-validate values that ``mi.traverse`` updated. Every error is a ``ValueError`` that names the
plugin, the parameter and the allowed range. Pure Python (no Mitsuba or Dr.Jit import).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence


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
