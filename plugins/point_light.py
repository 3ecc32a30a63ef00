r"""Point light with the scene format's attenuation (``point_light``).

An isotropic point light (a delta light: ``EmitterFlags.DeltaPosition``). A surface point at distance
``d`` receives ``intensity * att(d)`` with ``att(d) = 1 / (c0 + c1 d + c2 d^2)``.

Parameters
----------

============  ============  ===========  ==========================================================
Name          Type          Default      Meaning
============  ============  ===========  ==========================================================
position      point         (0, 0, 0)    Light position in world space (scene units).
intensity     RGB | float   1            ``Ip``: radiant intensity (W/sr when ``attenuation`` is
                                         ``[0, 0, 1]``; otherwise in the model's units). >= 0.
attenuation   [c0, c1, c2]  [1, 0, 0]    Attenuation coefficients, all >= 0 and not all zero; units
                                         1, 1/length and 1/length^2. The default is no attenuation.
shadows       boolean       false        Whether ``phong_integrator`` traces shadow rays to this light.
============  ============  ===========  ==========================================================

Exposed parameters (``mi.traverse``): ``position`` and ``attenuation`` (non-differentiable),
``intensity`` (differentiable), ``shadows`` (read-only: it changes which rays are traced).

With ``attenuation = [0, 0, 1]`` this is Mitsuba's ``point`` emitter (``intensity / d^2``), so Mitsuba's
own integrators render it identically. Mitsuba's integrators always test visibility; ``shadows`` is
only read by ``phong_integrator``.

Methods follow Mitsuba's ``point.cpp``: ``sample_direction`` returns the direction to the light with
``pdf = 1`` and ``delta = True``; ``eval_direction`` returns the same value as ``sample_direction`` for
the record's position; ``pdf_direction`` and ``eval`` (a point cannot be hit) return 0.
``sample_ray`` (light tracing) emits uniformly over the sphere with weight ``4 pi intensity``: light
tracers apply the physical ``1/d^2`` law themselves, so ``attenuation`` is not part of it.
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

from .loading import per_variant
from .numerics import norm
from .parameters import emitter_pointer, make_opaque, scalars, spectrum
from .properties import PropertyReader, check_color, check_range

NAME = "point_light"
PARAMETERS = ("position", "intensity", "attenuation", "shadows")

def register() -> None:
    """Register ``point_light`` with Mitsuba for the active variant."""
    mi.register_emitter(NAME, plugin_class())


def check_attenuation(plugin: str, coefficients) -> tuple[float, float, float]:
    """Validate ``[c0, c1, c2]``: finite, >= 0, not all zero."""
    coefficients = tuple(check_range(plugin, "attenuation", c, low=0.0) for c in coefficients)
    if len(coefficients) != 3 or not any(c > 0 for c in coefficients):
        raise ValueError(f"{plugin}: parameter 'attenuation' must be [c0, c1, c2] with all >= 0 and at "
                         f"least one > 0, got {coefficients}")
    return coefficients


def _define_class() -> type:
    class PointLight(mi.Emitter):
        """The ``point_light`` emitter; see :mod:`plugins.point_light`. ``spot_light`` derives from it."""

        plugin_name = NAME
        parameter_names = PARAMETERS

        def __init__(self, props):
            mi.Emitter.__init__(self, props)
            reader = PropertyReader(self.plugin_name, props, self.parameter_names)
            self.position = mi.Point3f(reader.vector("position", (0, 0, 0)))
            self.intensity = spectrum(reader.color("intensity", (1, 1, 1)))
            self.attenuation = mi.Vector3f(check_attenuation(self.plugin_name,
                                                             reader.vector("attenuation", (1, 0, 0))))
            self.shadows = reader.boolean("shadows", False)
            self.read_properties(reader)
            self.m_flags = mi.EmitterFlags.DeltaPosition
            self.m_needs_sample_3 = False
            self._update()

        def read_properties(self, reader) -> None:
            """Read the parameters a derived light adds (none here)."""

        def _update(self) -> None:
            """Validate the stored parameters after construction or ``mi.traverse`` updates."""
            if not all(math.isfinite(c) for c in scalars(self.position)):
                raise ValueError(f"{self.plugin_name}: parameter 'position' must be finite, got "
                                 f"{scalars(self.position)}")
            check_color(self.plugin_name, "intensity", scalars(self.intensity))
            check_attenuation(self.plugin_name, scalars(self.attenuation))
            make_opaque(self.position, self.intensity, self.attenuation)

        def falloff(self, to_light):
            """Intensity multiplier for the unit direction ``to_light`` from a point to the light (1)."""
            return 1.0

        def _radiance_at(self, distance, to_light):
            c = self.attenuation
            att = dr.rcp(c.x + distance * (c.y + distance * c.z))
            falloff = self.falloff(to_light)
            # Nothing arrives at the light's own position (no direction) or outside a cone, and nothing from
            # a zero intensity, even where att is inf (distance -> 0 with c0 = 0): no inf × 0 = NaN.
            scale = dr.select((distance > 0) & (falloff > 0), att * falloff, 0.0)
            return mi.Spectrum(dr.select(self.intensity > 0, self.intensity * scale, 0.0))

        def sample_direction(self, it, sample, active=True):
            offset = self.position - it.p
            distance = norm(offset)
            ds = mi.DirectionSample3f()
            ds.p = mi.Point3f(self.position)
            ds.n = mi.Normal3f(0.0)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.emitter = emitter_pointer(self)
            ds.d = offset * dr.rcp(distance)
            ds.dist = distance
            return ds, dr.select(active, self._radiance_at(distance, ds.d), 0.0)

        def eval_direction(self, it, ds, active=True):
            offset = ds.p - it.p
            distance = norm(offset)
            return dr.select(active, self._radiance_at(distance, offset * dr.rcp(distance)), 0.0)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval(self, si, active=True):
            return mi.Spectrum(0.0)

        def sample_position(self, time, sample, active=True):
            ps = mi.PositionSample3f()
            ps.p = mi.Point3f(self.position)
            ps.n = mi.Normal3f(0.0)
            ps.uv = mi.Point2f(0.5)
            ps.time = time
            ps.pdf = mi.Float(1.0)
            ps.delta = mi.Bool(True)
            return ps, mi.Float(1.0)

        def pdf_position(self, ps, active=True):
            return mi.Float(0.0)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            direction, weight = self.sample_emission_direction(sample3)
            ray = mi.Ray3f(mi.Point3f(self.position), direction)
            ray.time = time
            return ray, dr.select(active, mi.Spectrum(self.intensity * weight), 0.0)

        def sample_emission_direction(self, sample):
            """A light-tracing direction and its weight ``falloff / pdf`` (uniform sphere: ``4 pi``)."""
            return mi.warp.square_to_uniform_sphere(sample), 4 * dr.pi

        def bbox(self):
            return mi.ScalarBoundingBox3f(mi.ScalarPoint3f(scalars(self.position)))

        def traverse(self, cb):
            cb.put("position", self.position, mi.ParamFlags.NonDifferentiable)
            cb.put("intensity", self.intensity, mi.ParamFlags.Differentiable)
            cb.put("attenuation", self.attenuation, mi.ParamFlags.NonDifferentiable)
            cb.put("shadows", self.shadows, mi.ParamFlags.ReadOnly)

        def parameters_changed(self, keys):
            self._update()

        def to_string(self):
            return (f"{type(self).__name__}[position={scalars(self.position)}, "
                    f"intensity={scalars(self.intensity)}, attenuation={scalars(self.attenuation)}, "
                    f"shadows={self.shadows}]")

    return PointLight


#: The ``point_light`` class for the active variant (built on first use).
plugin_class = per_variant(_define_class)
