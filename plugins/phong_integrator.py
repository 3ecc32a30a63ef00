r"""Phong-model integrator (``phong_integrator``).

Renders the seed's illumination model ``I = ka Ia + sum_lights Ip att (kd cos(theta) + ks cos^n(alpha))``
deterministically ("direct" mode), or traces paths with the same BSDFs and lights ("path" mode).

Parameters
----------

==========  ===========  =========  ===================================================================
Name        Type         Default    Meaning
==========  ===========  =========  ===================================================================
ambient     RGB | float  0          ``Ia``: ambient light intensity, >= 0 (direct mode only).
mode        string       "direct"   ``"direct"`` or ``"path"`` (see below).
max_depth   integer      8          Path mode: longest path in segments, >= 1, as in Mitsuba's
                                    ``path`` (1: nothing, since delta lights are invisible;
                                    2: direct lighting only).
aovs        boolean      true       Whether ``sample`` also returns the AOVs listed below.
terms       string       see below  Phong mode: the model's terms to evaluate, comma-separated, out of
                                    ``ambient``, ``diffuse``, ``specular`` (default all three; ``""``:
                                    none). A term left out is 0 in the image and its AOV, and costs
                                    nothing: no ``ka`` lookup without ``ambient``, no BSDF lobe without
                                    its term, no light sampling or shadow rays without ``diffuse`` and
                                    ``specular``. Path mode accepts only the default.
==========  ===========  =========  ===================================================================

Exposed parameters (``mi.traverse``): ``ambient`` (differentiable); ``max_depth`` (read-only).

Lights: every emitter in the scene must be a delta light (``point_light``, ``spot_light``,
``directional_light`` or Mitsuba's ``point``, ``spot``, ``directional``); anything else raises
``ValueError`` when rendering (JIT variants: ``mi.render`` reports it as a ``RuntimeError`` whose
``__cause__`` is the ``ValueError``). Our lights cast shadows when their ``shadows`` parameter is
true; Mitsuba's lights always do. Shadow rays go to the light's position, or, for directional
lights, unbounded along ``-direction``.

Cost: in JIT variants ``sample`` runs once per render, tracing one vectorized kernel (lights are
unrolled in Python, BSDF calls are Dr.Jit virtual calls); scalar variants call it once per ray.

direct mode
    One deterministic evaluation per camera ray. On a hit, with ``bsdf = si.bsdf()``::

        I = bsdf.eval_attribute("ka") * ambient
            + sum over lights of  spec * bsdf.eval(ctx, si, si.to_local(ds.d))

    where ``ds, spec = light.sample_direction(si, ...)`` and ``spec = Ip att`` (0 when the shadow ray
    is blocked). With ``phong`` BSDFs in ``"classic"`` mode this is exactly the seed's model; other
    BSDFs (e.g. Mitsuba's ``diffuse``) are evaluated the same way and have no ambient term. The shading
    frame is Mitsuba's (interpolated vertex normals on meshes, never flipped towards the viewer). A
    miss gives 0. The camera ray's sample position is the sampler's business: with Mitsuba's
    ``stratified`` sampler (``jitter = false``), 1 sample per pixel and a ``box`` filter, every ray
    passes through its pixel's centre.

path mode
    Unidirectional path tracing: at each vertex, next-event estimation towards every delta light
    (deterministic, no light selection), then BSDF sampling of the next direction with the BSDF's own
    ``sample`` (use ``mode = "normalized"`` BSDFs for physically based images). No ambient term, no
    Russian roulette.

AOVs and the channel layout
---------------------------

``mi.render`` returns an ``(height, width, channels)`` tensor: the film's own channels, then the AOVs
in the order of :func:`aov_names`. The film's channels follow its ``pixel_format``: ``R, G, B`` for
Mitsuba's default ``"rgb"`` (no alpha), ``R, G, B, A`` for ``"rgba"``; monochrome variants force
``"luminance"`` (``Y``) or ``"luminance_alpha"`` (``Y, A``). Colour AOVs have the suffixes ``R, G, B``
(``Y`` in monochrome variants). :func:`channel_names` returns the full list.

===================  ==============================================================================
AOV                  Meaning (0 on a miss)
===================  ==============================================================================
ambient.R/G/B        ``ka Ia`` (direct mode only)
diffuse.R/G/B        sum over lights of ``spec * eval`` with only component 0 enabled (direct mode)
specular.R/G/B       the same with only component 1 enabled (direct mode)
depth                the camera ray's ``t`` at the hit: Mitsuba's perspective camera starts its
                     (unit-length) rays on the near plane, so ``t = |hit - eye| - near_clip / cos``
                     with ``cos`` the angle between ray and view axis (``near_clip`` default 0.01)
normal.X/Y/Z         world-space shading normal
position.X/Y/Z       world-space hit position
object_id            the BSDF's ``eval_attribute_1("object_id")`` + 1 (``phong``: its ``object_id``
                     + 1; other BSDFs: 1)
===================  ==============================================================================

In direct mode the image equals ``ambient + diffuse + specular``. Path mode has only the geometric AOVs
(``depth`` onwards).
"""

from __future__ import annotations

import drjit as dr
import mitsuba as mi

from harness.registry import DEFAULT_INTEGRATOR_MODE, INTEGRATOR_MODES, TERMS

from .loading import per_variant
from .parameters import make_opaque, scalars, spectrum
from .properties import PropertyReader, check_color

NAME = "phong_integrator"
MODES = INTEGRATOR_MODES
PARAMETERS = ("ambient", "mode", "max_depth", "aovs", "terms")
_GEOMETRY_AOVS = ("depth", "normal.X", "normal.Y", "normal.Z", "position.X", "position.Y", "position.Z",
                  "object_id")
_FILM_CHANNELS = {"rgb": ["R", "G", "B"], "rgba": ["R", "G", "B", "A"], "luminance": ["Y"],
                  "luminance_alpha": ["Y", "A"]}

def register() -> None:
    """Register ``phong_integrator`` with Mitsuba for the active variant."""
    mi.register_integrator(NAME, plugin_class())


def color_suffixes() -> tuple[str, ...]:
    """Channel suffixes of colour AOVs in the active variant: ``R, G, B`` or ``Y`` (mono)."""
    return ("Y",) if mi.is_monochromatic else ("R", "G", "B")


def aov_names(mode: str = DEFAULT_INTEGRATOR_MODE, aovs: bool = True) -> list[str]:
    """The integrator's AOV channels in output order, for the active variant.

    Parameters
    ----------
    mode : {"direct", "path"}
        The integrator's ``mode``.
    aovs : bool
        The integrator's ``aovs`` parameter; ``False`` gives no AOVs.
    """
    if mode not in MODES:
        raise ValueError(f"{NAME}: mode must be one of {MODES}, got {mode!r}")
    if not aovs:
        return []
    terms = TERMS if mode == "direct" else ()
    return [f"{term}.{c}" for term in terms for c in color_suffixes()] + list(_GEOMETRY_AOVS)


def channel_names(mode: str = DEFAULT_INTEGRATOR_MODE, *, aovs: bool = True,
                  pixel_format: str | None = None) -> list[str]:
    """Names of the channels of the tensor ``mi.render`` returns with this integrator, in order.

    Parameters
    ----------
    mode, aovs
        The integrator's parameters.
    pixel_format : str, optional
        The ``hdrfilm``'s ``pixel_format``; by default Mitsuba's: ``"rgb"``, or ``"luminance"`` in
        monochrome variants (which force luminance formats).
    """
    if pixel_format is None:
        pixel_format = "luminance" if mi.is_monochromatic else "rgb"
    if pixel_format not in _FILM_CHANNELS:
        raise ValueError(f"{NAME}: pixel_format must be one of {tuple(_FILM_CHANNELS)}, got {pixel_format!r}")
    return _FILM_CHANNELS[pixel_format] + aov_names(mode, aovs)


def casts_shadows(emitter) -> bool:
    """Whether shadow rays are traced to ``emitter``: its ``shadows`` flag, True for Mitsuba's lights."""
    return bool(getattr(emitter, "shadows", True))


def parse_terms(text: str, mode: str = DEFAULT_INTEGRATOR_MODE) -> tuple[str, ...]:
    """The ``terms`` parameter as a tuple in :data:`TERMS` order.

    Raises
    ------
    ValueError
        On an unknown or repeated term, or a ``terms`` other than all three in path mode.
    """
    names = [t.strip() for t in text.split(",")] if text.strip() else []
    for name in names:
        if name not in TERMS:
            raise ValueError(f"{NAME}: parameter 'terms' must list terms out of {', '.join(TERMS)}; "
                             f"got {name!r}")
    if len(set(names)) != len(names):
        raise ValueError(f"{NAME}: parameter 'terms' names a term twice: {text!r}")
    if mode == "path" and len(names) != len(TERMS):
        raise ValueError(f"{NAME}: parameter 'terms' applies to mode 'direct' only (path mode has no ambient "
                         f"term and samples the whole BSDF); got {text!r}")
    return tuple(t for t in TERMS if t in names)


def _read_terms(props, mode: str) -> tuple[str, ...]:
    if "terms" not in props:
        return TERMS
    if props.type("terms") is not props.Type.String:
        raise ValueError(f"{NAME}: parameter 'terms' must be a string such as 'ambient,diffuse', "
                         f"got {props.get('terms')!r}")
    return parse_terms(props.get("terms"), mode)


def bsdf_attribute(bsdf, method: str, name: str, si, active, zero):
    """``bsdf.<method>(name, si, active)``, or ``zero`` for a BSDF without that attribute.

    JIT variants already return 0 for a missing attribute; scalar Mitsuba 3.9 raises instead.
    """
    if not dr.is_jit_v(mi.Float) and not bsdf.has_attribute(name):
        return zero
    return getattr(bsdf, method)(name, si, active)


def _define_class() -> type:
    class PhongIntegrator(mi.SamplingIntegrator):
        """The ``phong_integrator``; see :mod:`plugins.phong_integrator`."""

        def __init__(self, props):
            mi.SamplingIntegrator.__init__(self, props)
            reader = PropertyReader(NAME, props, PARAMETERS)
            self.ambient = spectrum(reader.color("ambient", (0, 0, 0)))
            self.mode = reader.choice("mode", DEFAULT_INTEGRATOR_MODE, MODES)
            self.max_depth = reader.integer("max_depth", 8, low=1)
            self.aovs = reader.boolean("aovs", True)
            self.terms = _read_terms(props, self.mode)
            self._update()

        def _update(self) -> None:
            check_color(NAME, "ambient", scalars(self.ambient))
            make_opaque(self.ambient)

        def aov_names(self):
            return aov_names(self.mode, self.aovs)

        def sample(self, scene, sampler, ray, medium=None, active=True):
            emitters = self._delta_emitters(scene)
            si = scene.ray_intersect(ray, active)
            hit = active & si.is_valid()
            if not dr.is_jit_v(mi.Float) and not hit:  # scalar miss: si has no BSDF to ask
                return mi.Spectrum(0.0), False, [0.0] * len(self.aov_names())
            bsdf = si.bsdf(ray)
            if self.mode == "direct":
                color, terms = self._local_model(scene, si, bsdf, emitters, hit)
            else:
                color, terms = self._path(scene, sampler, ray, emitters, hit), []
            if not self.aovs:
                return color, hit, []
            channels = [term[i] for term in terms for i in range(len(color_suffixes()))]
            object_id = bsdf_attribute(bsdf, "eval_attribute_1", "object_id", si, hit, 0.0) + 1
            geometry = [si.t, *si.sh_frame.n, *si.p, object_id]
            return color, hit, [dr.select(hit, c, 0.0) for c in channels + geometry]

        def _delta_emitters(self, scene) -> list:
            emitters = list(scene.emitters())
            for emitter in emitters:
                if not mi.has_flag(emitter.flags(), mi.EmitterFlags.Delta):
                    raise ValueError(f"{NAME}: only delta lights (point, spot, directional) are supported, "
                                     f"got {emitter}")
            return emitters

        def _direct(self, scene, si, bsdf, emitters, contexts, active):
            """Sum over lights of ``spec * bsdf.eval(ctx)``, one sum per BSDF context."""
            totals = [mi.Spectrum(0.0) for _ in contexts]
            for emitter in emitters:
                ds, spec = emitter.sample_direction(si, mi.Point2f(0.5), active)
                lit = active & (ds.pdf > 0)
                if casts_shadows(emitter):
                    if mi.has_flag(emitter.flags(), mi.EmitterFlags.DeltaDirection):
                        shadow_ray = si.spawn_ray(ds.d)
                    else:
                        shadow_ray = si.spawn_ray_to(ds.p)
                    # not ``~``: in scalar variants masks are Python bools, and ~True == -2
                    lit &= dr.select(scene.ray_test(shadow_ray, lit), False, True)
                wo = si.to_local(ds.d)
                for k, ctx in enumerate(contexts):
                    value = bsdf.eval(ctx, si, wo, lit)
                    # A zero BSDF value adds nothing, even where spec overflowed to inf (inf × 0 = NaN). Only that
                    # case is masked: a select on value > 0 alone would also cut d/dks at ks = 0 in AD variants.
                    keep = lit & ((value != 0) | dr.isfinite(spec))
                    totals[k] += dr.select(keep, spec * value, 0.0)
            return totals

        def _local_model(self, scene, si, bsdf, emitters, hit):
            """The direct-mode colour and its (ambient, diffuse, specular) terms; terms left out are 0."""
            ambient = mi.Spectrum(0.0)
            if "ambient" in self.terms:
                ka = bsdf_attribute(bsdf, "eval_attribute", "ka", si, hit, mi.UnpolarizedSpectrum(0.0))
                ambient = dr.select(hit, mi.Spectrum(self.ambient * ka), 0.0)
            lobes = [term for term in ("diffuse", "specular") if term in self.terms]
            if not self.aovs and len(lobes) == 2:  # one BSDF call for both lobes
                (direct,) = self._direct(scene, si, bsdf, emitters, [mi.BSDFContext()], hit)
                return ambient + direct, []
            contexts = []
            for term in lobes:
                ctx = mi.BSDFContext()
                ctx.component = 0 if term == "diffuse" else 1
                contexts.append(ctx)
            # No lobe: no light sampling and no shadow rays at all.
            direct = (dict(zip(lobes, self._direct(scene, si, bsdf, emitters, contexts, hit), strict=True))
                      if lobes else {})
            diffuse = direct.get("diffuse", mi.Spectrum(0.0))
            specular = direct.get("specular", mi.Spectrum(0.0))
            color = ambient + diffuse + specular
            return color, ([ambient, diffuse, specular] if self.aovs else [])

        @dr.syntax
        def _path(self, scene, sampler, ray, emitters, active):
            """Path-traced radiance along ``ray`` (next-event estimation for the delta lights)."""
            ctx = mi.BSDFContext()
            ray = mi.Ray3f(ray)
            throughput = mi.Spectrum(1.0)
            radiance = mi.Spectrum(0.0)
            depth = mi.UInt32(1)
            active = mi.Bool(active) & (depth < self.max_depth)
            # The loop carries the small preliminary intersection, and only enters with a hit (in scalar
            # variants a miss has no BSDF to call).
            hit = scene.ray_intersect_preliminary(ray, active=active)
            active &= hit.is_valid()
            while active:
                si = hit.compute_surface_interaction(ray, active=active)
                bsdf = si.bsdf(ray)
                (direct,) = self._direct(scene, si, bsdf, emitters, [ctx], active)
                radiance += throughput * direct
                bs, weight = bsdf.sample(ctx, si, sampler.next_1d(active), sampler.next_2d(active), active)
                throughput *= weight
                ray = si.spawn_ray(si.to_world(bs.wo))
                depth += 1
                active &= (depth < self.max_depth) & (dr.max(throughput) > 0)
                hit = scene.ray_intersect_preliminary(ray, active=active)
                active &= hit.is_valid()
            return radiance

        def traverse(self, cb):
            cb.put("ambient", self.ambient, mi.ParamFlags.Differentiable)
            cb.put("max_depth", self.max_depth, mi.ParamFlags.ReadOnly)

        def parameters_changed(self, keys):
            self._update()

        def to_string(self):
            return (f"PhongIntegrator[mode={self.mode!r}, ambient={scalars(self.ambient)}, "
                    f"max_depth={self.max_depth}, aovs={self.aovs}, terms={','.join(self.terms)!r}]")

    return PhongIntegrator


#: The ``phong_integrator`` class for the active variant (built on first use).
plugin_class = per_variant(_define_class)
