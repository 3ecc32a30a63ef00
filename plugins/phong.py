r"""Phong BSDF (``phong``).

The seed's illumination model as a Mitsuba BSDF, in two flavours, with the Phong or the Blinn-Phong
specular term.

Parameters
----------

==========  ===========  =========  =================================================================
Name        Type         Default    Meaning
==========  ===========  =========  =================================================================
ka          RGB | float  0          Ambient reflection coefficient (unitless, each component >= 0).
                                    Not used by the BSDF itself: ``phong_integrator`` reads it
                                    through ``eval_attribute("ka")`` and adds ``ka * Ia``.
kd          RGB | float  0.5        Diffuse reflection coefficient (unitless, >= 0).
ks          RGB | float  0          Specular reflection coefficient (unitless, >= 0).
n           float        10         Specular (shininess) exponent, >= 0.
mode        string       "classic"  ``"classic"`` or ``"normalized"`` (see below).
model       string       "phong"    Specular term: ``"phong"`` (``cos^n(alpha)``, ``R.V``) or ``"blinn-phong"``
                                    (``cos^n(beta)``, ``N.H``); see below.
object_id   integer      0          Label >= 0 reported by ``eval_attribute_1("object_id")``;
                                    ``phong_integrator`` writes ``object_id + 1`` to its AOV.
==========  ===========  =========  =================================================================

In ``"normalized"`` mode ``kd + ks <= 1`` must hold in every RGB channel. RGB values may be given as
``{'type': 'rgb', 'value': [r, g, b]}``, a list of 3 numbers or one number (grey). In monochrome
variants colours become their luminance (see :mod:`plugins`).

Exposed parameters (``mi.traverse``): ``ka``, ``kd``, ``ks``, ``n`` (differentiable) and
``object_id`` (read-only). ``mode`` and ``model`` are structural and not exposed. Updates are validated like
construction-time values.

The model
---------

In the local shading frame (normal ``N = +z``) let ``V = si.wi`` point to the viewer, ``L = wo`` to
the light, ``cos(theta) = N.L``, ``R = 2 (N.L) N - L`` the mirror direction of ``L`` and
``cos(alpha) = R.V``. The specular factor is ``s = cos^n(alpha)`` where ``cos(alpha) > 0``, else 0
(so ``n = 0`` gives 1 on the lobe's hemisphere). It is evaluated as
``exp(n log1p(-|R - V|^2 / 2))``, which stays accurate and finite for huge ``n``.

- ``classic``: ``eval`` returns ``kd cos(theta) + ks s`` -- the seed's ``kd cos(theta) + ks cos^n(alpha)``
  with no ``1/pi``. Mitsuba's ``eval`` includes the cosine foreshortening, so the implied BRDF is
  ``kd + ks s / cos(theta)``: this model is neither energy conserving nor reciprocal, which is what a
  rasterizer implements. ``kd = R/pi`` reproduces Mitsuba's ``diffuse`` BSDF with reflectance ``R``.
- ``normalized``: the energy-conserving modified Phong BRDF
  ``f = kd/pi + ks (n + 2)/(2 pi) s``, and ``eval`` returns ``f cos(theta)``.

Blinn-Phong (``model = "blinn-phong"``)
------------------------------------------

With the half vector ``H = unit(V + L)`` and ``cos(beta) = N.H`` the specular factor is
``s = cos^n(beta)`` where ``cos(beta) > 0``, else 0, and 0 where ``V + L = 0`` (no half vector:
``|V + L|^2`` below the smallest normal float32, 2^-126, counts as 0 because Dr.Jit's kernels flush
subnormals to zero). It is evaluated as ``exp(n log1p(-h))`` with ``h = 1 - cos(beta) = |N - H|^2 / 2 =
(Hx^2 + Hy^2 + (1 - Hz)^2) / 2``, free of cancellation, so it stays accurate and finite for huge ``n``.
``s`` is symmetric in ``V`` and ``L`` (``V + L`` and ``L + V`` are bitwise equal).

- ``classic``: ``eval`` returns ``kd cos(theta) + ks s``, as for Phong.
- ``normalized``: ``f = kd/pi + ks C(n) s`` and ``eval`` returns ``f cos(theta)``, with

  ``C(n) = (n + 2)(n + 4) / (8 pi (2^(-n/2) + n))``,

  the exact normalization at normal incidence, where the directional albedo is largest (``docs/plugins.md``
  has the derivation and the measurement): with ``kd + ks <= 1`` the BSDF never reflects more than it
  receives, and reflects exactly ``kd + ks`` at normal incidence. ``C(0) = 1/pi``. It is computed as
  ``(n + 2)/(8 pi) * (n + 4)/(2^(-n/2) + n)``, which neither overflows for huge ``n`` nor minds ``2^(-n/2)``
  underflowing to 0. ``C(n) ~ n / (8 pi)`` for large ``n``: a quarter of Phong's ``(n + 2)/(2 pi)``.

The Phong and Blinn-Phong specular lobes have different shapes: ``N.H`` with exponent ``n`` is roughly
``R.V`` with exponent ``n/4``.

Both modes and models return 0 where ``cos(theta) <= 0`` (the light is behind the surface). There is no
condition on ``N.V``: a surface seen from behind is shaded by the same formula. ``eval`` ignores
``ctx.mode``: the classic model is not reciprocal, so integrators that trace importance from the
lights (``ptracer``) do not reproduce it; radiance-mode integrators (``phong_integrator``,
``direct``, ``path``) do.

Components: 0 is the diffuse term (``DiffuseReflection``), 1 the specular term (``GlossyReflection``).
``eval``, ``pdf`` and ``sample`` honour ``ctx.is_enabled(type, component)``, so an integrator can ask
for each term alone.

Sampling (both modes): pick the diffuse lobe with probability
``mean(kd) / (mean(kd) + mean(ks))`` (1 when both are zero), else the specular lobe. The diffuse lobe
is cosine-weighted (pdf ``cos(theta)/pi``). Phong's specular lobe is ``cos^n`` around the mirror
direction of ``wi`` (pdf ``(n + 1)/(2 pi) cos^n(alpha)``). Blinn-Phong's samples ``H`` with density
``(n + 1)/(2 pi) cos^n(beta)`` around ``N`` and reflects ``wi`` about it, ``wo = 2 (wi.H) H - wi``; the
pdf of ``wo`` is ``(n + 1)/(2 pi) cos^n(beta) / (4 wi.H)`` with ``wi.H = |wi + wo| / 2`` (unit
vectors), 0 where ``H`` is undefined. A sampled ``H`` with ``wi.H <= 0`` is rejected (pdf and weight 0): its
``wo`` has the half vector ``-H``, so the formula above is the density of the accepted samples.
Specular samples below the surface get weight 0. ``pdf`` is the density of the mixture over the upper
hemisphere and the sample weight is ``eval / pdf``.
"""

from __future__ import annotations

from collections import namedtuple

import drjit as dr
import mitsuba as mi

from harness.registry import BSDF_MODES, kernel_for, specular_models

from .loading import per_variant
from .numerics import cos_power, expm1
from .parameters import as_color3, float_parameter, float_value, make_opaque, scalars, spectrum
from .properties import PropertyReader, check_color, check_range

NAME = "phong"
MODES = BSDF_MODES
PARAMETERS = ("ka", "kd", "ks", "n", "mode", "model", "object_id")
_SPECTRAL_ATTRIBUTES = ("ka", "kd", "ks")
_FLOAT_ATTRIBUTES = ("n", "object_id")

# The stored float32 kd and ks may each round up by half an ulp (6e-8): allow that when re-checking.
_FLOAT32_SUM_SLACK = 2.5e-7
# |wi + wo|^2 below the smallest normal float32 means "no half vector": the LLVM kernels flush subnormals to 0.
_NO_HALF_VECTOR = 2.0**-126

def register() -> None:
    """Register ``phong`` with Mitsuba for the active variant."""
    mi.register_bsdf(NAME, plugin_class())


def mirror(v):
    """Mirror a local-frame direction about the normal ``+z``: ``2 (N.v) N - v``."""
    return mi.Vector3f(-v.x, -v.y, v.z)


def specular_factor(wi, wo, exponent):
    """``cos^n(alpha)`` with ``cos(alpha) = mirror(wo) . wi``, 0 where ``cos(alpha) <= 0``.

    ``mirror(wo) . wi = wo . mirror(wi)``, and the two squared distances are bitwise equal (mirroring
    only flips signs), so ``eval`` and the specular lobe's ``pdf`` use identical numbers.
    """
    return cos_power(dr.squared_norm(mirror(wo) - wi) * 0.5, exponent)


def half_vector(wi, wo):
    """``(H, inv_len, defined)``: ``H = unit(wi + wo)``, ``1/|wi + wo|`` and whether ``H`` exists.

    Where ``|wi + wo|^2`` is below the smallest normal float32 (``wi = -wo``) ``defined`` is false and
    ``H`` and ``inv_len`` are finite placeholders.
    """
    total = wi + wo
    length2 = dr.squared_norm(total)
    defined = length2 > _NO_HALF_VECTOR
    inv_len = dr.rsqrt(dr.select(defined, length2, 1))
    return total * inv_len, inv_len, defined


def blinn_specular_factor(half, defined, exponent):
    """``cos^n(beta)`` with ``cos(beta) = N.H``, 0 where ``N.H <= 0`` or ``H`` is undefined.

    ``1 - cos(beta) = |N - H|^2 / 2 = (Hx^2 + Hy^2 + (1 - Hz)^2) / 2`` for unit ``H``: no cancellation.
    """
    one_minus_cos = (dr.square(half.x) + dr.square(half.y) + dr.square(1 - half.z)) * 0.5
    return dr.select(defined, cos_power(one_minus_cos, exponent), 0)


def blinn_normalization(exponent):
    """``C(n) = (n + 2)(n + 4) / (8 pi (2^(-n/2) + n))`` as ``(n + 2)/(8 pi) * (n + 4)/(2^(-n/2) + n)``.

    No overflow for huge ``n`` (the second factor tends to 1; ``2^(-n/2)`` underflows to 0 harmlessly);
    ``C(0) = 1/pi``.
    """
    return (exponent + 2) * (0.125 * dr.inv_pi) * ((exponent + 4) / (dr.exp2(-0.5 * exponent) + exponent))


def sample_specular_lobe(axis, exponent, sample):
    """Sample ``cos^n`` around the unit vector ``axis``; pdf ``(n + 1)/(2 pi) cos^n``.

    ``cos = (1 - u)^(1/(n+1))`` is computed as ``exp(log(1 - u)/(n + 1))`` and ``1 - cos`` with
    ``expm1``, so ``sin`` stays accurate for huge ``n``. ``1 - u`` lies in ``(0, 1]``.
    """
    log_cos = dr.log(1 - sample.x) / (exponent + 1)
    cos_a = dr.exp(log_cos)
    sin_a = dr.sqrt(dr.maximum(-expm1(log_cos) * (1 + cos_a), 0))
    sin_phi, cos_phi = dr.sincos(2 * dr.pi * sample.y)
    return mi.Frame3f(axis).to_world(mi.Vector3f(sin_a * cos_phi, sin_a * sin_phi, cos_a))


def _phong_lobe(wi, wo, exponent):
    """Phong's cosⁿα; the lobe's density is its normalisation times it (no extra factor: None)."""
    return specular_factor(wi, wo, exponent), None


def _phong_sample(wi, exponent, sample):
    """A direction from Phong's lobe about the mirror direction; every one is valid (None)."""
    return sample_specular_lobe(mirror(wi), exponent, sample), None


def _blinn_phong_lobe(wi, wo, exponent):
    """Blinn-Phong's cosⁿβ, and the density's factor: H's density over 4 wi.H, wi.H = |wi + wo| / 2 (s = 0, and
    inv_len finite, without H)."""
    half, inv_len, defined = half_vector(wi, wo)
    return blinn_specular_factor(half, defined, exponent), 0.5 * inv_len


def _blinn_phong_sample(wi, exponent, sample):
    """A direction reflected about a half vector from the lobe about N; wi.H <= 0 is invalid: wo's half vector
    is then −H (or none), a direction the pdf does not count."""
    half = sample_specular_lobe(mi.Vector3f(0, 0, 1), exponent, sample)
    wi_dot_h = dr.dot(wi, half)
    return 2 * wi_dot_h * half - wi, wi_dot_h > 0


#: A specular model's kernel: its factor and density (``evaluate(wi, wo, n) -> (s, density factor or None)``),
#: its importance sampling (``sample(wi, n, sample2) -> (wo, valid or None)``) and the normalisation of ks in
#: the normalized mode.
_Lobe = namedtuple("_Lobe", "evaluate sample normalization")
_LOBES = {"phong": _Lobe(_phong_lobe, _phong_sample, lambda n: (n + 2) * dr.inv_two_pi),
          "blinn-phong": _Lobe(_blinn_phong_lobe, _blinn_phong_sample, blinn_normalization)}


def _define_class() -> type:
    diffuse_flags = mi.BSDFFlags.DiffuseReflection | mi.BSDFFlags.FrontSide
    specular_flags = mi.BSDFFlags.GlossyReflection | mi.BSDFFlags.FrontSide

    class PhongBSDF(mi.BSDF):
        """The ``phong`` BSDF; see :mod:`plugins.phong`."""

        def __init__(self, props):
            mi.BSDF.__init__(self, props)
            reader = PropertyReader(NAME, props, PARAMETERS)
            self.mode = reader.choice("mode", "classic", MODES)
            self.model = reader.choice("model", "phong", specular_models())
            try:
                self._lobe = kernel_for("this BSDF", _LOBES, self.model)
            except ValueError as error:  # a registered model this plugin has no kernel for
                raise ValueError(f"{NAME}: parameter {error}") from None
            rgb = {"ka": reader.color("ka", (0, 0, 0)), "kd": reader.color("kd", (0.5,) * 3),
                   "ks": reader.color("ks", (0, 0, 0))}
            exponent = reader.number("n", 10.0, low=0.0)
            self.object_id = reader.integer("object_id", 0, low=0)
            self._check_energy(rgb["kd"], rgb["ks"])
            self.ka, self.kd, self.ks = (spectrum(rgb[key]) for key in _SPECTRAL_ATTRIBUTES)
            self.n = float_parameter(exponent)
            self.m_components = [diffuse_flags, specular_flags]
            self.m_flags = diffuse_flags | specular_flags
            self._update()

        def _check_energy(self, kd, ks, slack: float = 0.0) -> None:
            """``kd + ks <= 1 + slack`` per channel in normalized mode (``slack``: float32 rounding)."""
            if self.mode == "normalized" and any(d + s > 1 + slack for d, s in zip(kd, ks, strict=True)):
                raise ValueError(f"{NAME}: mode 'normalized' needs kd + ks <= 1 in every channel, got "
                                 f"kd={tuple(kd)}, ks={tuple(ks)}")

        def _update(self) -> None:
            """Validate the stored parameters and derive the quantities used in evaluation."""
            for key in _SPECTRAL_ATTRIBUTES:
                check_color(NAME, key, scalars(getattr(self, key)))
            check_range(NAME, "n", scalars(self.n)[0], low=0.0)
            self._check_energy(scalars(self.kd), scalars(self.ks), slack=_FLOAT32_SUM_SLACK)
            n = float_value(self.n)
            if self.mode == "classic":
                self._kd_eval, self._ks_eval = mi.UnpolarizedSpectrum(self.kd), mi.UnpolarizedSpectrum(self.ks)
            else:
                self._kd_eval = self.kd * dr.inv_pi
                self._ks_eval = self.ks * self._lobe.normalization(n)
            self._lobe_norm = (n + 1) * dr.inv_two_pi
            mean_kd, mean_ks = dr.mean(self.kd, axis=0), dr.mean(self.ks, axis=0)
            total = mean_kd + mean_ks
            self._p_diffuse = dr.select(total > 0, mean_kd * dr.rcp(total), 1.0)
            self._n_eval = n
            make_opaque(self._kd_eval, self._ks_eval, self._lobe_norm, self._p_diffuse, self._n_eval)

        def _lobe_probabilities(self, ctx):
            """Probabilities of the diffuse and specular lobes for the components ``ctx`` enables."""
            diffuse_on = ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0)
            specular_on = ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1)
            if diffuse_on and specular_on:
                return self._p_diffuse, 1 - self._p_diffuse
            return (1.0 if diffuse_on else 0.0), (1.0 if specular_on else 0.0)

        def eval(self, ctx, si, wo, active=True):
            return self.eval_pdf(ctx, si, wo, active)[0]

        def pdf(self, ctx, si, wo, active=True):
            return self.eval_pdf(ctx, si, wo, active)[1]

        def eval_pdf(self, ctx, si, wo, active=True):
            cos_o = mi.Frame3f.cos_theta(wo)
            lit = active & (cos_o > 0)
            p_diffuse, p_specular = self._lobe_probabilities(ctx)
            value, pdf = mi.Spectrum(0.0), mi.Float(0.0)
            if ctx.is_enabled(mi.BSDFFlags.DiffuseReflection, 0):
                value += self._kd_eval * cos_o
                pdf += p_diffuse * cos_o * dr.inv_pi
            if ctx.is_enabled(mi.BSDFFlags.GlossyReflection, 1):
                s, density = self._lobe.evaluate(si.wi, wo, self._n_eval)
                value += self._ks_eval * (s if self.mode == "classic" else s * cos_o)
                lobe_pdf = p_specular * self._lobe_norm * s
                pdf += lobe_pdf if density is None else lobe_pdf * density
            return dr.select(lit, value, 0.0), dr.select(lit, pdf, 0.0)

        def sample(self, ctx, si, sample1, sample2, active=True):
            p_diffuse, _ = self._lobe_probabilities(ctx)
            choose_diffuse = sample1 < p_diffuse
            specular_wo, valid = self._lobe.sample(si.wi, self._n_eval, sample2)
            if valid is not None:
                active = active & (choose_diffuse | valid)
            wo = dr.select(choose_diffuse, mi.warp.square_to_cosine_hemisphere(sample2), specular_wo)
            value, pdf = self.eval_pdf(ctx, si, wo, active)
            bs = mi.BSDFSample3f(wo)
            bs.pdf = pdf
            bs.sampled_component = dr.select(choose_diffuse, mi.UInt32(0), mi.UInt32(1))
            bs.sampled_type = dr.select(choose_diffuse, mi.UInt32(+mi.BSDFFlags.DiffuseReflection),
                                        mi.UInt32(+mi.BSDFFlags.GlossyReflection))
            return bs, dr.select(active & (pdf > 0), value * dr.rcp(pdf), 0.0)

        def has_attribute(self, name, active=True):
            return mi.Bool(name in _SPECTRAL_ATTRIBUTES or name in _FLOAT_ATTRIBUTES)

        def eval_attribute(self, name, si, active=True):
            if name in _SPECTRAL_ATTRIBUTES:
                return dr.select(active, getattr(self, name), 0.0)
            return mi.UnpolarizedSpectrum(0.0)

        def eval_attribute_3(self, name, si, active=True):
            if name in _SPECTRAL_ATTRIBUTES:
                return dr.select(active, as_color3(getattr(self, name)), 0.0)
            return mi.Color3f(0.0)

        def eval_attribute_1(self, name, si, active=True):
            values = {"n": self._n_eval, "object_id": mi.Float(self.object_id)}
            return dr.select(active, values[name], 0.0) if name in values else mi.Float(0.0)

        def traverse(self, cb):
            for key in ("ka", "kd", "ks", "n"):
                cb.put(key, getattr(self, key), mi.ParamFlags.Differentiable)
            cb.put("object_id", self.object_id, mi.ParamFlags.ReadOnly)

        def parameters_changed(self, keys):
            self._update()

        def to_string(self):
            return (f"PhongBSDF[mode={self.mode!r}, model={self.model!r}, ka={scalars(self.ka)}, "
                    f"kd={scalars(self.kd)}, ks={scalars(self.ks)}, n={scalars(self.n)[0]:g}, "
                    f"object_id={self.object_id}]")

    return PhongBSDF


#: The ``phong`` class for the active variant (built on first use).
plugin_class = per_variant(_define_class)
