r"""Directional (parallel) light (``directional_light``).

Light arriving from infinitely far away along one direction (a delta light:
``EmitterFlags.Infinite | DeltaDirection``). Every surface point receives ``intensity``, with no
attenuation; the direction to the light is ``L = -direction``.

Parameters
----------

=============  ===========  ===========  =========================================================
Name           Type         Default      Meaning
=============  ===========  ===========  =========================================================
direction      vector       (0, 0, -1)   Direction in which the light travels (world space),
                                         normalized; must be non-zero.
intensity      RGB | float  1            ``Ip``: irradiance on a surface facing the light (W/m^2),
                                         >= 0.
shadows        boolean      false        Whether ``phong_integrator`` traces shadow rays to this light.
scene_center   point        (0, 0, 0)    Centre of a sphere bounding the scene.
scene_radius   float        10000        Radius of that sphere (scene units), > 0.
=============  ===========  ===========  =========================================================

Exposed parameters (``mi.traverse``): ``direction`` (re-normalized on update), ``intensity``
(differentiable), ``scene_center`` and ``scene_radius``; ``shadows`` is read-only.

Why a bounding sphere: Mitsuba tells its C++ ``directional`` emitter the scene's bounds through
``set_scene``, which Python emitters cannot override. ``sample_direction`` places the light at
``ds.p = it.p - direction * dist`` with ``dist = 2 max(scene_radius, |it.p - scene_center|)``, outside
the sphere, so that integrators which test visibility with ``spawn_ray_to(ds.p)`` (Mitsuba's
``direct`` and ``path``) see every occluder inside it. The default radius suits scenes that fit in a
sphere of radius 10^4 around the origin; pass the real bounds for larger ones. ``phong_integrator``
does not use the sphere: its shadow rays towards this light are unbounded.

This is Mitsuba's ``directional`` emitter with ``irradiance = intensity``: Mitsuba's integrators
render both identically. ``sample_ray`` starts rays on a disk of radius ``scene_radius`` facing the
light, with weight ``pi scene_radius^2 intensity``, as Mitsuba's emitter does. A directional light has
no position: ``sample_position`` is not implemented (Mitsuba's raises too).
"""

from __future__ import annotations

import math

import drjit as dr
import mitsuba as mi

from .loading import per_variant
from .parameters import emitter_pointer, float_parameter, float_value, make_opaque, scalars, spectrum
from .properties import PropertyReader, check_color, check_direction, check_range

NAME = "directional_light"
PARAMETERS = ("direction", "intensity", "shadows", "scene_center", "scene_radius")
DEFAULT_SCENE_RADIUS = 1e4

def register() -> None:
    """Register ``directional_light`` with Mitsuba for the active variant."""
    mi.register_emitter(NAME, plugin_class())


def _define_class() -> type:
    class DirectionalLight(mi.Emitter):
        """The ``directional_light`` emitter; see :mod:`plugins.directional_light`."""

        def __init__(self, props):
            mi.Emitter.__init__(self, props)
            reader = PropertyReader(NAME, props, PARAMETERS)
            self.direction = mi.Vector3f(check_direction(NAME, "direction",
                                                         reader.vector("direction", (0, 0, -1))))
            self.intensity = spectrum(reader.color("intensity", (1, 1, 1)))
            self.shadows = reader.boolean("shadows", False)
            self.scene_center = mi.Point3f(reader.vector("scene_center", (0, 0, 0)))
            radius = reader.number("scene_radius", DEFAULT_SCENE_RADIUS, low=0.0, low_exclusive=True)
            self.scene_radius = float_parameter(radius)
            self.m_flags = mi.EmitterFlags.Infinite | mi.EmitterFlags.DeltaDirection
            self.m_needs_sample_3 = False
            self._update()

        def _update(self) -> None:
            """Validate the stored parameters after construction or ``mi.traverse`` updates."""
            self._travel = mi.Vector3f(check_direction(NAME, "direction", scalars(self.direction)))
            check_color(NAME, "intensity", scalars(self.intensity))
            if not all(math.isfinite(c) for c in scalars(self.scene_center)):
                raise ValueError(f"{NAME}: parameter 'scene_center' must be finite, got "
                                 f"{scalars(self.scene_center)}")
            check_range(NAME, "scene_radius", scalars(self.scene_radius)[0], low=0.0, low_exclusive=True)
            self._radius = float_value(self.scene_radius)
            make_opaque(self._travel, self.intensity, self.scene_center, self._radius)

        def sample_direction(self, it, sample, active=True):
            radius = dr.maximum(self._radius, dr.norm(it.p - self.scene_center))
            ds = mi.DirectionSample3f()
            ds.dist = 2 * radius
            ds.p = it.p - self._travel * ds.dist
            ds.n = mi.Normal3f(self._travel)
            ds.uv = mi.Point2f(0.0)
            ds.time = it.time
            ds.pdf = mi.Float(1.0)
            ds.delta = mi.Bool(True)
            ds.emitter = emitter_pointer(self)
            ds.d = -self._travel
            return ds, dr.select(active, mi.Spectrum(self.intensity), 0.0)

        def eval_direction(self, it, ds, active=True):
            return dr.select(active, mi.Spectrum(self.intensity), 0.0)

        def pdf_direction(self, it, ds, active=True):
            return mi.Float(0.0)

        def eval(self, si, active=True):
            return mi.Spectrum(0.0)

        def sample_ray(self, time, sample1, sample2, sample3, active=True):
            offset = mi.warp.square_to_uniform_disk_concentric(sample2)
            frame = mi.Frame3f(self._travel)
            origin = self.scene_center + (frame.to_world(mi.Vector3f(offset.x, offset.y, 0)) - self._travel) \
                * self._radius
            ray = mi.Ray3f(origin, mi.Vector3f(self._travel))
            ray.time = time
            weight = mi.Spectrum(self.intensity * (dr.pi * dr.square(self._radius)))
            return ray, dr.select(active, weight, 0.0)

        def bbox(self):
            return mi.ScalarBoundingBox3f()

        def traverse(self, cb):
            cb.put("direction", self.direction, mi.ParamFlags.NonDifferentiable)
            cb.put("intensity", self.intensity, mi.ParamFlags.Differentiable)
            cb.put("shadows", self.shadows, mi.ParamFlags.ReadOnly)
            cb.put("scene_center", self.scene_center, mi.ParamFlags.NonDifferentiable)
            cb.put("scene_radius", self.scene_radius, mi.ParamFlags.NonDifferentiable)

        def parameters_changed(self, keys):
            self._update()

        def to_string(self):
            return (f"{type(self).__name__}[direction={scalars(self._travel)}, "
                    f"intensity={scalars(self.intensity)}, shadows={self.shadows}, "
                    f"scene_center={scalars(self.scene_center)}, radius={scalars(self.scene_radius)[0]:g}]")

    return DirectionalLight


#: The ``directional_light`` class for the active variant (built on first use).
plugin_class = per_variant(_define_class)
