"""How an image was made: each factor of the renderer's pipeline identified by a fit, not by rendering every
combination.

A renderer's "Gouraud" mode may light every pixel, its flat mode take a vertex's colour (OpenGL's provoking
vertex), its specular term be Blinn-Phong's, its viewer sit at infinity, its PNG hold linear codes. Pass/fail
against the reference says none of that; comparing with our images of each way to make it does. The factors
(:data:`harness.registry.PIPELINE_FACTORS`) are fitted one at a time, each with the others at their current
best: from the scene's own pipeline, each move changes the one factor whose change gains most, until none
gains (a steepest coordinate descent, so that a wrong specular model is not first half-explained by an exponent
limit):

- ``transfer``: the output's transfer curve (the format's own, linear codes in a PNG, sRGB-encoded float, a
  power curve with γ fitted in closed form: log stored = log(linear)/γ by least squares);
- ``clamp``: none, the colour clamped where the model is evaluated, ambient + diffuse and specular clamped each,
  ambient + diffuse saturated alone (:data:`harness.registry.CONVENTIONS`);
- ``viewer``: local or at infinity; ``exponent_limit``: none or n clamped to a fitted maximum (a bounded 1-D
  search over log n);
- ``shading``: flat at the centroid, per pixel or at the provoking vertex (first or last), Gouraud and Phong
  interpolated in screen space or perspective-correctly; ``specular_model``: each registered one;
- ``gating``: the specular term gated by N·L > 0 or not.

Our images come from :mod:`harness.validate.pipelines` and go through the output's display (clip, curve,
quantisation) before they are compared. A factor moves off its current value only when that gains more than the
display's rounding (``floor``): candidates that render alike for the scene (a plane, whose face and vertex
normals coincide; ks = 0, where the viewer does not matter) never move it, so no factor is named that does not
change the image.

Distances are RMS differences over the reference's interior (the silhouette and self-occlusion bands left out:
every rasterizer decides edge pixels its own way) off the faces a shadow touches (each method places shadows its
own way, and a renderer's shadows are judged apart, :mod:`harness.validate.shadows`), leaving out the
:data:`TRIM_SHARE` of pixels that differ most (stray edge pixels of visibility, not of shading).
:func:`identify` says whether the pipeline found *matches* (no further from the image than the display's
rounding) and whether it *contradicts* the scene: a match whose factors are not the scene's (another shading
method than asked, a deviation such as the provoking vertex, another specular model, a convention), at most
:data:`CLEARLY_BETTER` × the distance of the asked method made as the scene says. An image that is merely nearer
to another pipeline (a wrong exponent n/4 resembles Blinn-Phong's wider lobe) is not called that: it fails the
thresholds instead. A factor whose own gain is that clear is named even when nothing matches (a PNG of linear
codes from a renderer with a second fault).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from harness.registry import (
    CONVENTIONS,
    DEFAULT_SPECULAR_MODEL,
    PIPELINE_FACTORS,
    SHADING_METHODS,
    SHADINGS,
    STANDARD_CONVENTIONS,
    specular_model,
    specular_models,
)
from harness.scene import model as m
from harness.validate.display import Display
from harness.validate.pipelines import Frame, Pipeline, render_pipeline

#: The nearest pipeline contradicts the asked method when at most this share of the asked method's distance.
CLEARLY_BETTER = 0.5
#: The share of the compared pixels with the largest differences left out of each distance (module docstring).
TRIM_SHARE = 0.02
#: Moves of the descent at most: one factor changes per move (the one that gains most), and a pipeline differs
#: from the scene's in at most every factor once.
MAX_STEPS = 2 * len(PIPELINE_FACTORS)
#: The power curves fitted: γ outside this range is no display's.
GAMMA_RANGE = (1.2, 3.5)
#: The linear values the γ fit uses: away from black (log → −∞, where 8-bit codes are coarsest) and the clip.
GAMMA_FIT_RANGE = (0.02, 0.95)
#: The exponent limit is searched in log n to this precision (1 %: far finer than a highlight shows).
LIMIT_TOLERANCE = 0.01


def scene_model(scene: m.Scene) -> str:
    """The specular model of the scene's materials ("phong" when they mix: the seed's)."""
    models = {scene.material_of(obj).model for obj in scene.objects}
    return models.pop() if len(models) == 1 else DEFAULT_SPECULAR_MODEL


def asked_pipeline(scene: m.Scene, shading: str) -> Pipeline:
    """The pipeline the scene asks for in ``shading`` mode, with the rasterizer's own free choices."""
    return Pipeline(shading, SHADING_METHODS[shading].variants[-1 if shading == "flat" else 0], scene_model(scene))


def candidates(scene: m.Scene) -> list[Pipeline]:
    """Every shading method (variants and deviations) with every specular model, the scene's own model first;
    the most per-pixel methods first (ties go to them)."""
    own = scene_model(scene)
    base = [Pipeline(name, variant, own) for name in reversed(SHADINGS)
            for variant in SHADING_METHODS[name].variants + SHADING_METHODS[name].deviations]
    return base + [dataclasses.replace(c, model=other) for other in specular_models() if other != own for c in base]


def _limit_words(limit: float) -> str:
    return f"{limit:.3g}"


def pipeline_name(pipeline: Pipeline, own: str, display: Display | None = None) -> str:
    """``phong, screen``, ``flat, provoking last``, ``phong, perspective, blinn-phong, infinite viewer`` …: the
    method, then each factor that is not the scene's."""
    parts = [pipeline.shading if pipeline.variant == "centroid" else f"{pipeline.shading}, {pipeline.variant}"]
    if pipeline.model != own:
        parts.append(pipeline.model)
    for factor in ("clamp", "viewer", "gating"):
        value = getattr(pipeline, factor)
        if value != STANDARD_CONVENTIONS[factor]:
            parts.append(CONVENTIONS[factor][value].label)
    if pipeline.exponent_limit is not None:
        parts.append(CONVENTIONS["exponent_limit"]["limited"].label.format(value=_limit_words(pipeline.exponent_limit)))
    if display is not None and display.curve is not None:
        parts.append(CONVENTIONS["transfer"][display.curve].label.format(value=f"{display.gamma or 0:.2g}"))
    return ", ".join(parts)


def trimmed_rms(image: np.ndarray, candidate: np.ndarray, mask: np.ndarray) -> float:
    """RMS of the per-pixel difference (largest over RGB) over ``mask``, without the largest :data:`TRIM_SHARE`."""
    if not mask.any():
        return 0.0
    error = np.sort(np.abs(image[mask] - candidate[mask]).max(axis=-1))
    kept = error[:max(1, int(np.ceil(len(error) * (1 - TRIM_SHARE))))]
    return float(np.sqrt(np.mean(kept**2)))


class PipelineRenders:
    """Our scene-referred image of each pipeline of one scene, rendered once (shared by its shading modes)."""

    def __init__(self, scene: m.Scene):
        self.scene = scene
        self._frame: Frame | None = None
        self._images: dict[Pipeline, np.ndarray] = {}

    @property
    def frame(self) -> Frame:
        if self._frame is None:
            self._frame = Frame.of(self.scene)
        return self._frame

    def image(self, pipeline: Pipeline) -> np.ndarray:
        if pipeline not in self._images:
            self._images[pipeline] = render_pipeline(self.frame, pipeline)
        return self._images[pipeline]


@dataclass
class Factor:
    """One factor's fit: the value found and its distance, and the best other value and its."""

    name: str
    value: str
    distance: float
    runner_up: str | None
    runner_up_distance: float | None
    #: The value is not the scene's (a convention, another method or model), and so contradicts it.
    deviates: bool = False
    #: The fitted parameter of the value: γ of a power curve, the exponent limit.
    fitted: float | None = None

    def to_json(self) -> dict:
        return {"value": self.value, "fitted": self.fitted, "distance": self.distance, "runner_up": self.runner_up,
                "runner_up_distance": self.runner_up_distance, "deviates": self.deviates}


@dataclass
class Identification:
    """The pipeline found, the asked method's best, every distance computed, each factor's evidence, and
    whether the image matches the pipeline found and contradicts the scene."""

    asked: str
    best: str
    asked_best: str
    distances: dict[str, float] = field(default_factory=dict)
    contradicts: bool = False
    matches: bool = False
    #: The pipeline found and the display it was seen through (its transfer curve fitted).
    pipeline: Pipeline | None = None
    display: Display | None = None
    own: str = DEFAULT_SPECULAR_MODEL
    scene: m.Scene | None = None
    factors: dict[str, Factor] = field(default_factory=dict)
    #: The factors named although nothing matches (module docstring), in :data:`PIPELINE_FACTORS` order.
    named: list[str] = field(default_factory=list)
    #: The asked method's nearest variant made as the scene says (``asked_best``), seen through the format's
    #: own display: what a contradiction is measured against.
    asked_pipeline: Pipeline | None = None

    @property
    def meanings(self) -> list[str]:
        """What each deviating factor of the pipeline found says of the renderer, a clause each."""
        return [_meaning(name, self) for name in self.conventions]

    @property
    def sentence(self) -> str:
        d = self.distances
        if not self.matches:
            nearest = f"matches none of the methods (nearest: {self.best}, rmse {_rmse_words(d[self.best])})"
            return "; ".join([nearest] + [f"but {words}" for words in self.meanings])
        if not self.contradicts:
            return f"matches {self.best} (rmse {_rmse_words(d[self.best])})"
        return (f"asked for {self.asked}; matches {self.best} (rmse {_rmse_words(d[self.best])}) far better than "
                f"{self.asked_best} ({_rmse_words(d[self.asked_best])}): " + "; ".join(self.meanings))

    @property
    def conventions(self) -> dict[str, str]:
        """The deviating factors' values named in the verdict (factor -> value)."""
        return {name: self.factors[name].value for name in PIPELINE_FACTORS
                if name in self.factors and self.factors[name].deviates and (self.matches or name in self.named)}

    def to_json(self) -> dict:
        return {"asked": self.asked, "nearest": self.best, "matches": self.matches, "asked_best": self.asked_best,
                "contradicts": self.contradicts, "distances": self.distances, "conventions": self.conventions,
                "factors": {name: f.to_json() for name, f in self.factors.items()}}


#: Distances below this are float32 arithmetic, not a difference (the tests' FLOAT32_AGREEMENT): said as
#: such, so that a sentence does not carry rounding noise.
NOISE = 1e-5


def _rmse_words(distance: float) -> str:
    return f"< {NOISE:.0e}" if distance < NOISE else f"{distance:.2g}"


def _meaning(factor: str, found: Identification) -> str:
    """A clause on what ``factor``'s value found says of the renderer."""
    return ("its " if factor == "specular_model" else "this renderer ") + _what(factor, found)


def _what(factor: str, found: Identification) -> str:
    pipeline, display = found.pipeline, found.display
    if factor == "shading":
        if pipeline.variant in CONVENTIONS["shading"]:
            return CONVENTIONS["shading"][pipeline.variant].means + f" in its {SHADING_METHODS[found.asked].label} mode"
        what = SHADING_METHODS[pipeline.shading].does
        if (pipeline.shading, pipeline.variant) == ("flat", "per pixel"):
            what = "lights every pixel with the face normal"
        return f"{what} in its {SHADING_METHODS[found.asked].label} mode"
    if factor == "specular_model":
        return (f"specular term is {specular_model(pipeline.model).lobe}, not the scene's "
                f"{specular_model(found.own).label}")
    if factor == "transfer":
        standard = "sRGB" if display.srgb else "none (a float image holds linear values)"
        return CONVENTIONS["transfer"][display.curve].means.format(value=f"{display.gamma or 0:.2g}",
                                                                   standard=standard)
    if factor == "exponent_limit":
        return CONVENTIONS[factor]["limited"].means.format(value=_limit_words(pipeline.exponent_limit),
                                                           top=_limit_words(largest_exponent(found.scene)))
    return CONVENTIONS[factor][getattr(pipeline, factor)].means


class _Search:
    """The coordinate descent of :func:`identify`: distances of (pipeline, display) pairs, memoised."""

    def __init__(self, image, mask, renders: PipelineRenders, own: str):
        self.image, self.mask, self.renders, self.own = image, mask, renders, own
        self.distances: dict[str, float] = {}
        self._stored: dict[bool, np.ndarray] = {}  # the image's stored values over the mask, by sRGB codes or not
        self._memo: dict[tuple[Pipeline, Display], float] = {}
        self._limits: dict[tuple[Pipeline, Display], float | None] = {}

    def distance(self, pipeline: Pipeline, display: Display) -> float:
        key = (pipeline, display)
        if key not in self._memo:
            rgb = display.apply(self.renders.image(pipeline))
            self._memo[key] = trimmed_rms(self.image, rgb, self.mask)
            self.distances.setdefault(pipeline_name(pipeline, self.own, display), self._memo[key])
        return self._memo[key]

    def options(self, factor: str, pipeline: Pipeline, display: Display, scene: m.Scene) -> dict:
        """Each value of ``factor`` (its name -> (pipeline, display)) with the others as they are."""
        if factor == "transfer":
            curves = ["linear", "gamma"] if display.srgb else ["srgb", "gamma"]
            out = {"format": (pipeline, dataclasses.replace(display, curve=None, gamma=None))}
            for curve in curves:
                gamma = self.fit_gamma(pipeline, display) if curve == "gamma" else None
                if curve != "gamma" or gamma is not None:
                    out[curve] = (pipeline, dataclasses.replace(display, curve=curve, gamma=gamma))
            return out
        if factor == "shading":
            return {f"{name}, {variant}": (dataclasses.replace(pipeline, shading=name, variant=variant), display)
                    for name in reversed(SHADINGS)
                    for variant in SHADING_METHODS[name].variants + SHADING_METHODS[name].deviations}
        if factor == "specular_model":
            return {model: (dataclasses.replace(pipeline, model=model), display) for model in specular_models()}
        if factor == "exponent_limit":
            unlimited = dataclasses.replace(pipeline, exponent_limit=None)
            out = {"none": (unlimited, display)}
            if (unlimited, display) not in self._limits:
                self._limits[unlimited, display] = self.fit_limit(unlimited, display, scene)
            limit = self._limits[unlimited, display]
            if limit is not None:
                out["limited"] = (dataclasses.replace(pipeline, exponent_limit=limit), display)
            return out
        values = [STANDARD_CONVENTIONS[factor], *CONVENTIONS[factor]]
        return {value: (dataclasses.replace(pipeline, **{factor: value}), display) for value in values}

    def fit_gamma(self, pipeline: Pipeline, display: Display) -> float | None:
        """γ of stored = linear^(1/γ) by least squares in logs, over the pixels our clipped image puts inside
        :data:`GAMMA_FIT_RANGE`; None where that is no display's γ (:data:`GAMMA_RANGE`) or nothing is there."""
        linear = np.clip(self.renders.image(pipeline), display.low if display.low is not None else 0.0,
                         display.high if display.high is not None else np.inf)[self.mask]
        if display.srgb not in self._stored:  # the same for every curve tried: the file is read one way
            self._stored[display.srgb] = display.stored(self.image)[self.mask]
        stored = self._stored[display.srgb]
        use = (linear > GAMMA_FIT_RANGE[0]) & (linear < GAMMA_FIT_RANGE[1]) & (stored > 0)
        if use.sum() < 3:
            return None
        x, y = np.log(linear[use]), np.log(stored[use])
        inverse = float(np.dot(x, y) / np.dot(x, x))
        if not inverse > 0:
            return None
        gamma = 1.0 / inverse
        return round(gamma, 2) if GAMMA_RANGE[0] <= gamma <= GAMMA_RANGE[1] else None

    def fit_limit(self, pipeline: Pipeline, display: Display, scene: m.Scene) -> float | None:
        """The exponent limit nearest the image: a bounded search over log n below the scene's largest
        exponent (None where every exponent is at most 1: no limit a display's rounding could tell)."""
        from scipy.optimize import minimize_scalar

        top = largest_exponent(scene)
        if not top > 1.0:
            return None
        result = minimize_scalar(
            lambda log_n: self.distance(dataclasses.replace(pipeline, exponent_limit=float(np.exp(log_n))), display),
            bounds=(0.0, float(np.log(top))), method="bounded", options={"xatol": LIMIT_TOLERANCE})
        return float(np.exp(result.x))


def largest_exponent(scene: m.Scene) -> float:
    """The largest exponent an exponent limit could cut: of the shiny materials' n and the spots' exponents."""
    exponents = [scene.material_of(obj).n for obj in scene.objects if np.any(np.asarray(scene.material_of(obj).ks) > 0)]
    exponents += [light.exponent for light in scene.lights if isinstance(light, m.SpotLight)]
    return max(exponents, default=0.0)


def _value(factor: str, pipeline: Pipeline, display: Display) -> str:
    if factor == "transfer":
        return display.curve or "format"
    if factor == "shading":
        return f"{pipeline.shading}, {pipeline.variant}"
    if factor == "specular_model":
        return pipeline.model
    if factor == "exponent_limit":
        return "none" if pipeline.exponent_limit is None else "limited"
    return getattr(pipeline, factor)


def _deviates(factor: str, value: str, asked: Pipeline) -> bool:
    if factor == "shading":
        shading, variant = value.split(", ", 1)
        return shading != asked.shading or variant in SHADING_METHODS[shading].deviations
    if factor == "specular_model":
        return value != asked.model
    return value != STANDARD_CONVENTIONS[factor]


def identify(image: np.ndarray, scene: m.Scene, shading: str, mask: np.ndarray, *, display: Display | None = None,
             floor: float = 0.0, renders: PipelineRenders | None = None) -> Identification:
    """Fit the renderer's pipeline to ``image`` over ``mask`` (module docstring).

    ``display`` is the output's clip and quantisation (its transfer curve is fitted here; default: none);
    ``floor`` the display's rounding (RMS over ``mask``): what a match may differ by, and the gain below which
    no factor moves; ``renders`` our images of this scene's pipelines, read and filled.
    """
    if shading not in SHADINGS:
        raise ValueError(f"shading: must be one of {SHADINGS}, got {shading!r}")
    image = np.asarray(image, dtype=np.float64)
    display = display if display is not None else Display()
    renders = renders if renders is not None else PipelineRenders(scene)
    own = scene_model(scene)
    asked = asked_pipeline(scene, shading)
    lit = mask & ~renders.frame.shadowed_pixels()
    search = _Search(image, lit if lit.any() else mask, renders, own)
    pipeline, shown = asked, dataclasses.replace(display, curve=None, gamma=None)
    path = [(pipeline, shown)]
    for _ in range(MAX_STEPS):
        current = search.distance(pipeline, shown)
        if current <= floor:  # a match: no other value can gain more than the floor
            break
        moves = []
        for factor in PIPELINE_FACTORS:
            options = search.options(factor, pipeline, shown, scene)
            moves += [(search.distance(*option), option) for option in options.values()]
        distance, option = min(moves, key=lambda move: move[0])
        if not distance < current - floor:
            break
        pipeline, shown = option
        path.append(option)
    if search.distance(pipeline, shown) > floor:
        # No match: an image that no pipeline explains would lead the descent through many small gains (a
        # broader lobe, another method…) to a "nearest" of every factor changed. Keep the clear steps only.
        kept = 0
        while (kept + 1 < len(path)
               and search.distance(*path[kept + 1]) <= CLEARLY_BETTER * search.distance(*path[kept])):
            kept += 1
        pipeline, shown = path[kept]
    if pipeline.shading == shading and pipeline.variant in SHADING_METHODS[shading].variants:
        # A free choice of the asked method: the nearest variant names it (a gain below the floor moved nothing).
        pipeline = min((dataclasses.replace(pipeline, variant=v) for v in SHADING_METHODS[shading].variants),
                       key=lambda p: search.distance(p, shown))
    best_distance = search.distance(pipeline, shown)
    # The asked method as the scene makes it, seen through the output's own display: what a contradiction beats.
    plain = dataclasses.replace(display, curve=None, gamma=None)
    asked_variants = [dataclasses.replace(asked, variant=v) for v in SHADING_METHODS[shading].variants]
    asked_best = min(asked_variants, key=lambda p: search.distance(p, plain))
    asked_distance = search.distance(asked_best, plain)
    factors, named = {}, []
    for factor in PIPELINE_FACTORS:
        options = search.options(factor, pipeline, shown, scene)
        found = _value(factor, pipeline, shown)
        others = sorted((v for v in options if v != found), key=lambda v: search.distance(*options[v]))
        runner = others[0] if others else None
        deviates = _deviates(factor, found, asked)
        fitted = {"transfer": shown.gamma, "exponent_limit": pipeline.exponent_limit}.get(factor)
        factors[factor] = Factor(factor, found, best_distance, runner,
                                 search.distance(*options[runner]) if runner else None, deviates, fitted)
        standard = [v for v in options if not _deviates(factor, v, asked)]
        if deviates and standard:
            without = min(search.distance(*options[v]) for v in standard)
            if best_distance <= CLEARLY_BETTER * without and without - best_distance > floor:
                named.append(factor)
    matches = best_distance <= floor
    deviating = any(f.deviates for f in factors.values())
    contradicts = (deviating and matches and best_distance <= CLEARLY_BETTER * asked_distance
                   and asked_distance - best_distance > floor)
    best_name = pipeline_name(pipeline, own, shown)
    search.distances[best_name] = best_distance
    asked_name = pipeline_name(asked_best, own)
    search.distances.setdefault(asked_name, asked_distance)
    return Identification(shading, best_name, asked_name, search.distances, contradicts, matches, pipeline, shown,
                          own, scene, factors, named, asked_best)

