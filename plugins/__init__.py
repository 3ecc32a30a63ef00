"""Mitsuba 3 plugins for the seed's Phong illumination model, written in Python on Dr.Jit.

Plugins (each module's docstring is its reference; :data:`NAMES` lists them):

- :mod:`plugins.phong`              BSDF ``phong``: the textbook ``kd cos(theta) + ks cos^n(alpha)`` model
  ("classic") or the energy-conserving modified Phong BRDF ("normalized").
- :mod:`plugins.point_light`        emitter ``point_light``: point light with ``1/(c0 + c1 d + c2 d^2)``
  attenuation.
- :mod:`plugins.spot_light`         emitter ``spot_light``: point light restricted to a cone, ``cos^e(psi)``
  falloff.
- :mod:`plugins.directional_light`  emitter ``directional_light``: parallel light.
- :mod:`plugins.phong_integrator`   integrator ``phong_integrator``: one deterministic evaluation of the
  model per camera ray (plus ambient, shadows and AOVs), or a path tracer.

What they share, one concern a module, each pure Python at import time (Mitsuba must not be imported before
:func:`harness.mitsuba.variant.configure_llvm` has run):

- :mod:`plugins.loading`     each plugin's class per variant; :func:`plugins.loading.load_dict`
- :mod:`plugins.properties`  reading and validating a plugin's ``mi.Properties``
- :mod:`plugins.parameters`  parameter storage that ``mi.traverse`` can update in every variant
- :mod:`plugins.numerics`    float32-accurate ``log1p``, ``expm1``, ``cos^n`` and vector length

The vocabulary (specular models, terms, integrator modes) and the spot cone's edge are :mod:`harness.registry`'s,
the only part of the harness the plugins import.

Mitsuba only accepts Python plugins for the variant that is active when they are registered, and the
classes derive from that variant's ``mi.BSDF``/``mi.Emitter``/``mi.SamplingIntegrator``. Call
:func:`register` after ``mi.set_variant`` (``harness.mitsuba.variant.select_variant`` does).

Every plugin validates its parameters on construction and on ``mi.traverse`` updates, raising
``ValueError`` that names the plugin, the parameter and the allowed range. ``mi.load_dict`` wraps
such errors in a ``RuntimeError`` carrying the traceback text; :func:`plugins.loading.load_dict` re-raises
them as ``ValueError``.

Supported variants are the RGB and monochrome ones (e.g. ``scalar_rgb``, ``llvm_ad_rgb``,
``llvm_ad_mono``, ``cuda_ad_rgb``). In monochrome variants every RGB colour parameter becomes its
luminance ``0.212671 R + 0.715160 G + 0.072169 B`` (Mitsuba's own rule for RGB values in mono mode),
and range checks still apply to each RGB channel. A grey scene therefore renders in mono exactly like
any channel of its RGB render; for coloured scenes the mono image is the model evaluated with
luminances, which differs from the luminance of the RGB image.
"""

from __future__ import annotations

import importlib

#: Our plugins' names as registered with Mitsuba, each also its module's name. Mitsuba's own lights are
#: ``point``, ``spot`` and ``directional``: ours are told apart by the ``_light`` suffix.
NAMES = ("phong", "point_light", "spot_light", "directional_light", "phong_integrator")

_registered_variants: set[str] = set()


def register() -> None:
    """Register all plugins for the active Mitsuba variant.

    Idempotent per variant: a second call in the same variant does nothing, and a call after switching
    variants registers classes built on the new variant's base classes.

    Raises
    ------
    ValueError
        When no variant is set, or the variant is spectral or polarized (the plugins take RGB
        colours and return unpolarized RGB or monochrome values).
    """
    import mitsuba as mi

    variant = mi.variant()
    if variant is None:
        raise ValueError("plugins.register(): no Mitsuba variant is set; call mitsuba.set_variant() first")
    if variant in _registered_variants:
        return
    if mi.is_spectral or mi.is_polarized:
        raise ValueError(f"plugins.register(): variant {variant!r} is not supported; use an RGB or mono "
                         "variant such as 'llvm_ad_rgb', 'llvm_ad_mono' or 'scalar_rgb'")
    for name in NAMES:
        importlib.import_module(f"{__name__}.{name}").register()
    _registered_variants.add(variant)
