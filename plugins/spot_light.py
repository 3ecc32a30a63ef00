r"""Spot light (``spot_light``).

A ``point_light`` whose emission is restricted to a cone (the seed's Figure 9-7). With ``psi``
the angle between the spot's axis and the ray from the light to the surface point, the intensity is
multiplied by

- ``cos^e(psi)`` where ``psi <= cutoff`` and ``cos(psi) > 0``,
- ``0^e`` where ``psi <= cutoff`` and ``cos(psi) <= 0`` (only possible for ``cutoff >= 90``): 1 for
  ``e = 0`` (``0^0 = 1``: a flat spot lights its whole cone), else 0,
- 0 outside the cone (``psi > cutoff``).

``cos^e`` is evaluated as ``exp(e log1p(-h))`` with ``h = 1 - cos(psi) = |axis + to_light|^2 / 2``, and
the cone test is ``h <= 1 - cos(cutoff)`` with ``1 - cos(cutoff)`` from :func:`harness.registry.cone_edge`
(float64, without cancellation; exact at 90 and 180 degrees), so narrow cones stay accurate in float32,
``psi = cutoff`` is inside in every variant, and nothing produces NaN.

Parameters
----------

============  ============  ===========  ==========================================================
Name          Type          Default      Meaning
============  ============  ===========  ==========================================================
position      point         (0, 0, 0)    Light position in world space.
direction     vector        (0, 0, 1)    Spot axis (world space), normalized; must be non-zero.
cutoff        float         20           Cone half-angle ``psi_max`` in degrees, in [0, 180].
                                         0 lights only the axis itself (a set of measure zero,
                                         i.e. nothing); 180 lights every direction.
exponent      float         0            Falloff exponent ``e`` >= 0 (0: hard-edged spot).
intensity     RGB | float   1            ``Ip`` on the axis, >= 0 (see ``point_light``).
attenuation   [c0, c1, c2]  [1, 0, 0]    As for ``point_light``.
shadows       boolean       false        Whether ``phong_integrator`` traces shadow rays to this light.
============  ============  ===========  ==========================================================

Exposed parameters (``mi.traverse``): those of ``point_light`` plus ``direction`` (re-normalized on
update), ``cutoff`` and ``exponent``.

Relation to Mitsuba's ``spot``: with ``exponent = 0``, ``attenuation = [0, 0, 1]`` and
``beam_width = cutoff_angle = cutoff`` Mitsuba's spot has a hard edge and the same ``intensity/d^2``
inside, so both render the same image except, possibly, at pixels whose ``psi`` is within float32
rounding of the cutoff (Mitsuba tests ``cos(psi) > cos(cutoff)`` after its own transform). For
``exponent > 0`` there is no matching setting: Mitsuba's falloff is linear in ``psi`` between
``beam_width`` and ``cutoff_angle``.

``sample_ray`` samples the cone uniformly and weights by ``falloff / pdf`` (no ``attenuation``, as for
``point_light``).
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

from harness.registry import cone_edge

from . import point_light
from .loading import per_variant
from .numerics import cos_power
from .parameters import float_parameter, float_value, make_opaque, scalars
from .properties import check_direction, check_range

NAME = "spot_light"
PARAMETERS = point_light.PARAMETERS + ("direction", "cutoff", "exponent")

def register() -> None:
    """Register ``spot_light`` with Mitsuba for the active variant."""
    mi.register_emitter(NAME, plugin_class())


def _define_class() -> type:
    class SpotLight(point_light.plugin_class()):
        """The ``spot_light`` emitter; see :mod:`plugins.spot_light`."""

        plugin_name = NAME
        parameter_names = PARAMETERS

        def read_properties(self, reader) -> None:
            self.direction = mi.Vector3f(check_direction(NAME, "direction",
                                                         reader.vector("direction", (0, 0, 1))))
            self.cutoff = float_parameter(reader.number("cutoff", 20.0, low=0.0, high=180.0))
            self.exponent = float_parameter(reader.number("exponent", 0.0, low=0.0))

        def _update(self) -> None:
            super()._update()
            self._axis = mi.Vector3f(check_direction(NAME, "direction", scalars(self.direction)))
            cutoff = check_range(NAME, "cutoff", scalars(self.cutoff)[0], low=0.0, high=180.0)
            exponent = check_range(NAME, "exponent", scalars(self.exponent)[0], low=0.0)
            self._cone_h = mi.Float(cone_edge(cutoff))
            self._zero_power = 1.0 if exponent == 0 else 0.0
            self._exponent = float_value(self.exponent)
            make_opaque(self._axis, self._cone_h, self._exponent)

        def falloff(self, to_light):
            """``cos^e(psi)`` inside the cone, 0 outside; ``to_light`` is the unit direction to the light."""
            h = dr.squared_norm(self._axis + to_light) * 0.5
            inside = dr.select(h < 1, cos_power(h, self._exponent), self._zero_power)
            return dr.select(h <= self._cone_h, inside, 0.0)

        def sample_emission_direction(self, sample):
            cos_cutoff = 1 - self._cone_h
            local = mi.warp.square_to_uniform_cone(sample, cos_cutoff)
            direction = mi.Frame3f(self._axis).to_world(local)
            pdf = mi.warp.square_to_uniform_cone_pdf(local, cos_cutoff)
            return direction, self.falloff(-direction) * dr.rcp(pdf)

        def traverse(self, cb):
            super().traverse(cb)
            cb.put("direction", self.direction, mi.ParamFlags.NonDifferentiable)
            cb.put("cutoff", self.cutoff, mi.ParamFlags.NonDifferentiable)
            cb.put("exponent", self.exponent, mi.ParamFlags.Differentiable)

        def to_string(self):
            return (super().to_string()[:-1] + f", direction={scalars(self._axis)}, "
                    f"cutoff={scalars(self.cutoff)[0]:g}, exponent={scalars(self.exponent)[0]:g}]")

    return SpotLight


#: The ``spot_light`` class for the active variant (built on first use).
plugin_class = per_variant(_define_class)
