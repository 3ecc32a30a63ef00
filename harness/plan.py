"""Model only what a scene requires: a render plan per backend, derived from the scene.

A :class:`Plan` says what a render computes: the colour flavour (mono when every colour that contributes
is grey), which lights and which of the model's terms are evaluated, which lights trace shadow rays, and
how many samples each pixel takes. :func:`derive_plan` derives the *minimal* plan, which renders the same
image as the *full* plan (:func:`full_plan`: rgb, every term, every light, shadow rays wherever a light
asks) while skipping work that cannot change a pixel:

- mono instead of rgb when every colour entering a modelled term is grey (Mitsuba's ``llvm_ad_mono``
  computes one channel; a grey colour's luminance is the colour itself, so the three channels of the rgb
  image equal the mono image up to float32 rounding);
- a term is skipped when its coefficients are zero (ambient: ``Ia = 0`` or ``ka = 0`` everywhere;
  diffuse / specular: no light, or ``kd`` / ``ks = 0`` in every material); a light is left out when its
  intensity is zero or no material reflects direct light;
- a light that asks for shadows traces them only when some object may lie between a lit surface point
  and the light (:func:`occlusion`, a sound and conservative test: in doubt the rays stay);
- one sample at the pixel centre unless anti-aliasing is asked for: the lights are delta lights and the
  model is local, so nothing else varies over a pixel.

What each backend can switch: Mitsuba everything (variant, lights, shadows, the ``phong_integrator``'s
``terms``); the rasterizer only the lights, their shadow rays and the samples — it always shades three
channels and every term, so a plan for it lists those decisions in :attr:`Plan.not_applied` (measured
savings there come from the lights and shadows alone).

>>> from harness.scene import load_scene
>>> plan = derive_plan(load_scene("scenes/diffuse_sphere.toml"))  # doctest: +SKIP
>>> plan.mono, plan.terms, plan.reasons[0]  # doctest: +SKIP
(True, ('ambient', 'diffuse'), 'mono: every colour that contributes is grey ...')
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, fields, replace

import numpy as np

from harness.scene import model as m
from harness.vocabulary import BACKENDS, GEOMETRIES, PLAN_NAMES, TERMS

#: The shadow test's margin, relative to the scene's extent (1 + its largest |coordinate|): an occluder
#: must clear a separating plane by this much. Shadow rays start up to (1 + max|p|) * 1500 * 2^-24
#: (about 9e-5 of that extent) off the surface (Mitsuba's spawn offset, which the rasterizer copies); a
#: margin 10x larger covers that offset and float32 positions.
SEPARATION_MARGIN = 1e-3


@dataclass(frozen=True)
class Plan:
    """What one render of one scene computes, and why. Frozen; :meth:`to_dict` is JSON-serialisable.

    Attributes
    ----------
    backend : {"mitsuba", "raster"}
    geometry : {"analytic", "mesh"}
        The surfaces rendered: Mitsuba's exact shapes or triangle meshes (the rasterizer: always "mesh").
        Shadow decisions depend on it.
    scene_hash : str
        :meth:`harness.scene.Scene.content_hash` of the scene the plan was derived for.
    mono : bool
        One colour channel (Mitsuba's ``*_mono`` variants) instead of RGB.
    lights : tuple of int
        Indices into ``scene.lights`` of the lights evaluated.
    light_types : tuple of str
        Their types (``point``, ``spot``, ``directional``), sorted, each once.
    shadow_lights : tuple of int
        Indices of the lights that trace shadow rays.
    ambient, diffuse, specular : bool
        Which of the model's terms are evaluated.
    samples_per_pixel : int
        Mitsuba's spp; the rasterizer's K × K supersampling grid. 1: the pixel centre.
    not_applied : tuple of str
        Decisions of this plan that the backend has no switch for (it computes those anyway).
    reasons : tuple of str
        One line per decision, saying why.
    """

    backend: str
    geometry: str
    scene_hash: str
    mono: bool
    lights: tuple[int, ...]
    light_types: tuple[str, ...]
    shadow_lights: tuple[int, ...]
    ambient: bool
    diffuse: bool
    specular: bool
    samples_per_pixel: int
    not_applied: tuple[str, ...]
    reasons: tuple[str, ...]

    @property
    def terms(self) -> tuple[str, ...]:
        """The evaluated terms, in the model's order (``ambient``, ``diffuse``, ``specular``)."""
        return tuple(term for term in TERMS if getattr(self, term))

    def to_dict(self) -> dict:
        """Plain JSON types: tuples become lists."""
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}

    @classmethod
    def from_dict(cls, data: dict) -> Plan:
        """The inverse of :meth:`to_dict`.

        Raises
        ------
        ValueError
            When ``data`` lacks a field of the plan or has one it does not know.
        """
        names = [f.name for f in fields(cls)]
        if set(data) != set(names):
            raise ValueError(f"plan: expected the fields {', '.join(names)}; missing "
                             f"{sorted(set(names) - set(data))}, unknown {sorted(set(data) - set(names))}")
        return cls(**{k: tuple(v) if isinstance(v, list) else v for k, v in data.items()})


# -- derivation ----------------------------------------------------------------------------------------------

def _check(backend: str, geometry: str | None, samples_per_pixel: int) -> str:
    """Validate the arguments of the plan functions; returns the geometry."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: must be one of {BACKENDS}, got {backend!r}")
    if geometry is None:
        geometry = "analytic" if backend == "mitsuba" else "mesh"
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry: must be one of {GEOMETRIES}, got {geometry!r}")
    if backend == "raster" and geometry != "mesh":
        raise ValueError("geometry: the rasterizer renders meshes only; use geometry='mesh' "
                         "(or leave it out)")
    if isinstance(samples_per_pixel, bool) or not isinstance(samples_per_pixel, int) or samples_per_pixel < 1:
        raise ValueError(f"samples_per_pixel: must be an integer >= 1, got {samples_per_pixel!r}")
    if backend == "raster" and math.isqrt(samples_per_pixel) ** 2 != samples_per_pixel:
        raise ValueError(f"samples_per_pixel: the rasterizer samples a K x K grid; give a square (ssaa**2), "
                         f"got {samples_per_pixel}")
    return geometry


def _label(index: int, light: m.Light) -> str:
    return f"lights[{index}] ({light.type})"


def _positive(color) -> bool:
    return any(c > 0 for c in color)


def _grey(color) -> bool:
    return color[0] == color[1] == color[2]


def _samples_reason(samples_per_pixel: int, backend: str) -> str:
    if samples_per_pixel == 1:
        return "1 sample at the pixel centre: delta lights only, the local model, no anti-aliasing requested"
    k = math.isqrt(samples_per_pixel)
    grid = f" ({k}x{k})" if backend == "raster" else ""
    return f"{samples_per_pixel} samples per pixel{grid}: requested"


def full_plan(scene: m.Scene, backend: str = "mitsuba", *, geometry: str | None = None,
              samples_per_pixel: int = 1) -> Plan:
    """Model everything: rgb, every term, every light, shadow rays for every light that asks.

    This is what the backends render when not told otherwise.

    Parameters
    ----------
    scene
        The scene.
    backend : {"mitsuba", "raster"}
    geometry : {"analytic", "mesh"}, optional
        Default: "analytic" for Mitsuba, "mesh" for the rasterizer.
    samples_per_pixel : int
        Mitsuba's spp, or the rasterizer's ``ssaa ** 2``.
    """
    geometry = _check(backend, geometry, samples_per_pixel)
    lights = tuple(range(len(scene.lights)))
    return Plan(backend=backend, geometry=geometry, scene_hash=scene.content_hash(), mono=False,
                lights=lights, light_types=tuple(sorted({light.type for light in scene.lights})),
                shadow_lights=tuple(i for i in lights if scene.lights[i].shadows), ambient=True, diffuse=True,
                specular=True, samples_per_pixel=samples_per_pixel, not_applied=(),
                reasons=("full: rgb, every term, every light, shadow rays for every light that asks",
                         _samples_reason(samples_per_pixel, backend)))


def derive_plan(scene: m.Scene, backend: str = "mitsuba", *, geometry: str | None = None,
                samples_per_pixel: int = 1) -> Plan:
    """The minimal plan: only what can change a pixel of ``scene`` (see the module docstring).

    Parameters
    ----------
    scene
        The scene.
    backend : {"mitsuba", "raster"}
    geometry : {"analytic", "mesh"}, optional
        The surfaces Mitsuba renders (default "analytic"); the rasterizer's are meshes.
    samples_per_pixel : int
        Samples asked for: Mitsuba's local model takes exactly 1; the rasterizer ``ssaa ** 2``
        (anti-aliasing, kept as asked).

    Raises
    ------
    ValueError
        For an unknown backend or geometry, or a sample count the backend cannot take.
    """
    geometry = _check(backend, geometry, samples_per_pixel)
    if backend == "mitsuba" and samples_per_pixel != 1:
        raise ValueError("samples_per_pixel: Mitsuba's local model is deterministic, one sample at the pixel "
                         "centre; use 1 (path mode renders with the full plan)")
    used = [scene.materials[name] for name in dict.fromkeys(obj.material for obj in scene.objects)]
    reasons: list[str] = []

    lights: list[int] = []
    if not scene.lights:
        reasons.append("no lights: the scene has none")
    elif not any(_positive(mat.kd) or _positive(mat.ks) for mat in used):
        reasons.append("no lights: kd = ks = 0 in every material, nothing reflects direct light")
    else:
        for i, light in enumerate(scene.lights):
            if _positive(light.intensity):
                lights.append(i)
            else:
                reasons.append(f"{_label(i, light)} left out: zero intensity")
        if lights:
            reasons.append("lights modelled: " + ", ".join(_label(i, scene.lights[i]) for i in lights))

    terms, term_reasons = _terms(scene, used, bool(lights))
    mono, mono_reason = _flavour(scene, used, terms, lights)
    reasons.insert(0, mono_reason)
    reasons.extend(term_reasons)

    shadow_lights = []
    for i in lights:
        light = scene.lights[i]
        if not light.shadows:
            continue
        why = occlusion(scene, i, geometry=geometry, diffuse=terms["diffuse"], specular=terms["specular"])
        if why:
            shadow_lights.append(i)
            reasons.append(f"shadow rays for {_label(i, light)}: {why}")
        else:
            reasons.append(f"no shadow rays for {_label(i, light)}: {_unblocked_reason(scene)}")
    reasons.append(_samples_reason(samples_per_pixel, backend))

    not_applied = []
    if backend == "raster":
        if mono:
            not_applied.append("mono")
            reasons.append("mono not applied: the rasterizer always shades three channels")
        for term in TERMS:
            # Without lights the rasterizer's light loop is empty: the diffuse and specular terms are skipped.
            if not terms[term] and (term == "ambient" or lights):
                not_applied.append(term)
                reasons.append(f"{term} term not applied: the rasterizer has no switch for it and "
                               "evaluates it (to 0)")
    return Plan(backend=backend, geometry=geometry, scene_hash=scene.content_hash(), mono=mono,
                lights=tuple(lights), light_types=tuple(sorted({scene.lights[i].type for i in lights})),
                shadow_lights=tuple(shadow_lights), ambient=terms["ambient"], diffuse=terms["diffuse"],
                specular=terms["specular"], samples_per_pixel=samples_per_pixel,
                not_applied=tuple(not_applied), reasons=tuple(reasons))


def _terms(scene: m.Scene, used: list[m.Material], lit: bool) -> tuple[dict[str, bool], list[str]]:
    """Which terms can be non-zero, and a reason for each."""
    terms, reasons = {}, []
    if not _positive(scene.ambient):
        terms["ambient"], why = False, "ambient term skipped: Ia = 0"
    elif not any(_positive(mat.ka) for mat in used):
        terms["ambient"], why = False, "ambient term skipped: ka = 0 in every material"
    else:
        terms["ambient"], why = True, "ambient term: Ia > 0 and ka > 0"
    reasons.append(why)
    for term, key in (("diffuse", "kd"), ("specular", "ks")):
        if not lit:
            terms[term], why = False, f"{term} term skipped: no light is modelled"
        elif not any(_positive(getattr(mat, key)) for mat in used):
            terms[term], why = False, f"{term} term skipped: {key} = 0 in every material"
        else:
            terms[term], why = True, f"{term} term: {key} > 0"
        reasons.append(why)
    return terms, reasons


def _flavour(scene: m.Scene, used: list[m.Material], terms: dict[str, bool],
             lights: list[int]) -> tuple[bool, str]:
    """Mono when every colour entering a modelled term is grey (each factor: mono takes luminances apart)."""
    colours = []
    if terms["ambient"]:
        colours.append(("ambient", scene.ambient))
        colours += [(f"materials.{mat.name}.ka", mat.ka) for mat in used]
    for term, key in (("diffuse", "kd"), ("specular", "ks")):
        if terms[term]:
            colours += [(f"materials.{mat.name}.{key}", getattr(mat, key)) for mat in used]
    if terms["diffuse"] or terms["specular"]:
        colours += [(f"lights[{i}].intensity", scene.lights[i].intensity) for i in lights]
    for name, colour in colours:
        if not _grey(colour):
            return False, f"rgb: {name} = {[float(c) for c in colour]} is not grey"
    return True, ("mono: every colour that contributes is grey (Mitsuba: llvm_ad_mono; scalar_rgb has no "
                  "mono flavour in the PyPI build)")


# -- the shadow test -----------------------------------------------------------------------------------------

def occlusion(scene: m.Scene, light_index: int, *, geometry: str = "analytic", diffuse: bool = True,
              specular: bool = True) -> str | None:
    """Why some object may block ``scene.lights[light_index]`` from a lit surface point, or ``None``.

    ``None`` is a proof that shadow rays to that light never hit anything where the model is non-zero:

    - a *receiver* is an object whose material has a modelled ``kd`` or ``ks`` and that the light can
      reach (a rectangle lit from behind cannot: its N·L <= 0 everywhere);
    - no receiver shadows itself where N·L > 0: a rectangle is planar; an analytic sphere or cylinder (and
      a faceted mesh of one) is part of the boundary of a convex solid whose outward normal supports it,
      so a ray leaving where N·L > 0 never re-enters. Smooth meshes can (their interpolated normal may face
      the light where the facet does not), and so can teapots and mesh files;
    - for every other object A and receiver B a plane separates A from every segment between B and a
      point light (the convex hull of B and the light; for a directional light, B swept towards it), with
      :data:`SEPARATION_MARGIN`. Objects are bounded by convex polytopes that contain every rendering of
      them: the cube around a sphere, the box around a cylinder, a rectangle's corners, the teapot's Bezier
      control points, a mesh file's vertices.

    Parameters
    ----------
    scene
        The scene.
    light_index
        The light, an index into ``scene.lights``.
    geometry : {"analytic", "mesh"}
        Whether spheres and cylinders are rendered exactly or as their meshes.
    diffuse, specular
        Whether those terms are modelled (an object reflecting only unmodelled terms receives nothing).
    """
    light = scene.lights[light_index]
    hulls = [obj.hull_points() for obj in scene.objects]
    points = np.concatenate(hulls + [np.zeros((1, 3))])  # the origin too: extent >= 0 with no objects
    if not isinstance(light, m.DirectionalLight):
        points = np.concatenate([points, np.asarray(light.position, dtype=np.float64)[None]])
    margin = SEPARATION_MARGIN * (1.0 + float(np.abs(points).max()))
    for receiver in scene.objects:
        material = scene.material_of(receiver)
        reflects = (diffuse and _positive(material.kd)) or (specular and _positive(material.ks))
        if not (reflects and receiver.may_face(light, distance=margin, cosine=SEPARATION_MARGIN)):
            continue
        why = receiver.self_shadowing(geometry)
        if why:
            return f"{receiver.name} {why}"
        for blocker in scene.objects:
            if blocker.index != receiver.index and not _separated(hulls[blocker.index], hulls[receiver.index],
                                                                  light, margin):
                return f"{blocker.name} may lie between {receiver.name} and the light"
    return None


def _unblocked_reason(scene: m.Scene) -> str:
    if len(scene.objects) == 1:
        obj = scene.objects[0]
        # Planar or convex: a lone object of unknown convexity that reflects a modelled term keeps the rays.
        return (f"the only object, {obj.name}, is {obj.convexity}: it can only shadow itself where N·L <= 0, "
                "which the model already zeroes")
    return ("no object can shadow itself where N·L > 0, and a plane separates every other object from the "
            "segments between each lit object and the light")


def _separated(blocker: np.ndarray, receiver: np.ndarray, light: m.Light, margin: float) -> bool:
    """Whether a plane separates the hull of ``blocker`` from every receiver-to-light segment by ``margin``.

    A linear feasibility problem in (w, b), |w_i| <= 1: w·a <= b - margin for the blocker's points a,
    w·q >= b + margin for the receiver's points and the point light's position q; a directional light's
    direction towards it, d, must not leave the receiver's side (w·d >= 0).
    """
    from scipy.optimize import linprog

    rows = [np.column_stack([blocker, -np.ones(len(blocker))])]
    if isinstance(light, m.DirectionalLight):
        far_side = receiver
        towards_light = -np.asarray(light.direction, dtype=np.float64)
        extra_rows, extra_bounds = [np.append(-towards_light, 0.0)[None]], [0.0]
    else:
        far_side = np.concatenate([receiver, np.asarray(light.position, dtype=np.float64)[None]])
        extra_rows, extra_bounds = [], []
    rows.append(np.column_stack([-far_side, np.ones(len(far_side))]))
    a_ub = np.concatenate(rows + extra_rows)
    b_ub = np.concatenate([np.full(len(blocker) + len(far_side), -margin), extra_bounds])
    result = linprog(np.zeros(4), A_ub=a_ub, b_ub=b_ub, bounds=[(-1, 1)] * 3 + [(None, None)], method="highs")
    return result.status == 0  # feasible; infeasible or numerically unsure: not separated (keep the rays)


# -- applying a plan -----------------------------------------------------------------------------------------

def resolve_plan(plan: str | Plan, scene: m.Scene, backend: str, *, geometry: str | None = None,
                 samples_per_pixel: int = 1) -> Plan:
    """``"minimal"``, ``"full"`` or a :class:`Plan`, as a plan for this render.

    Raises
    ------
    ValueError
        For another name, or a plan derived for another backend, geometry, sample count or scene.
    """
    if isinstance(plan, str):
        if plan not in PLAN_NAMES:
            raise ValueError(f"plan: must be one of {PLAN_NAMES} or a Plan, got {plan!r}")
        make = derive_plan if plan == "minimal" else full_plan
        return make(scene, backend, geometry=geometry, samples_per_pixel=samples_per_pixel)
    if not isinstance(plan, Plan):
        raise ValueError(f"plan: must be one of {PLAN_NAMES} or a Plan, got {type(plan).__name__}")
    geometry = _check(backend, geometry, samples_per_pixel)
    wanted_values = {"backend": backend, "geometry": geometry, "samples_per_pixel": samples_per_pixel}
    for name, wanted in wanted_values.items():
        if getattr(plan, name) != wanted:
            raise ValueError(f"plan: derived for {name} {getattr(plan, name)!r}, rendering with {wanted!r}; "
                             f"derive it with {name}={wanted!r}")
    if plan.scene_hash != scene.content_hash():
        raise ValueError("plan: derived for another scene (its scene_hash differs); derive it from this "
                         "scene")
    return plan


def planned_scene(scene: m.Scene, plan: Plan) -> m.Scene:
    """``scene`` with only the plan's lights, each casting shadows only if the plan says so (the switches
    the rasterizer has)."""
    lights = tuple(replace(scene.lights[i], shadows=i in plan.shadow_lights) for i in plan.lights)
    return replace(scene, lights=lights)
