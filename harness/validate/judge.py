"""Judging one image against the references: thresholds (default: calibrated on our own rasterizer), problems
the metrics do not show (a black, reflected, wrongly sized or NaN image), and where a failure lies."""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from harness.registry import CHECK_MASKS, TERMS
from harness.validate.diagnose import locate, orientation, rms
from harness.validate.display import Display, display_for
from harness.validate.methods import Identification, PipelineRenders
from harness.validate.references import Reference
from harness.validate.shadows import ShadowFinding
from harness.vocabulary import VALIDATE_BASELINE_FACTOR

#: The masks that default thresholds check (the registry says why the silhouette band is not one).
DEFAULT_CHECK_MASKS = CHECK_MASKS


#: A correct implementation of a shading method may differ from ours in its free choices (perspective-
#: correct or screen-space interpolation, where flat shading evaluates the model, float32 arithmetic);
#: twice our error leaves room for those. In Phong mode, whose own error is small, shading mistakes such as
#: a wrong n exceed it many times over; in flat and Gouraud mode, whose own error is large, only gross
#: ones do (which is why reflected images are recognised separately, by ORIENTATION_GAIN).
BASELINE_FACTOR = VALIDATE_BASELINE_FACTOR
#: Radiance is a sum of non-negative terms, which rounding keeps non-negative; below this (a millionth of white)
#: a value is a sign error, not noise.
NEGATIVE_TOLERANCE = 1e-6


@dataclass
class Check:
    """One threshold: ``metric@mask`` of the test image against the reference, with ours for comparison."""

    metric: str
    mask: str
    limit: float
    value: float | None
    ours: float | None

    @property
    def key(self) -> str:
        return f"{self.metric}@{self.mask}"

    @property
    def passed(self) -> bool:
        """Whether the test image's value meets the threshold, as :func:`harness.metrics.check_thresholds` judges
        it (no value: failed)."""
        from harness.metrics.thresholds import meets

        return self.value is not None and meets(self.metric, self.value, self.limit)


@dataclass
class Verdict:
    """How one image fared.

    ``problem`` names what went wrong beyond numbers (None when the checks ran and decided alone);
    ``location`` where a failing image differs most from ours (:func:`locate`); ``checks`` the thresholds on
    the ``against`` reference and ``skipped`` those on masks this scene lacks; ``other`` the same metrics
    against the other reference, as ``key -> (test, ours)``; ``reports`` the full
    :func:`harness.metrics.compare` tables of the test image and of ours against each reference, keyed by
    its geometry (``mesh``, ``ours_mesh``, ``analytic``, ``ours_analytic``).
    """

    passed: bool
    problem: str | None = None
    location: str | None = None
    checks: list[Check] = field(default_factory=list)
    failures: list[str] = field(default_factory=list)
    skipped: list[str] = field(default_factory=list)
    other: dict[str, tuple[float | None, float | None]] = field(default_factory=dict)
    reports: dict[str, dict] = field(default_factory=dict)
    display: str | None = None
    #: The display the references were judged through (None: scene-referred, judged as they are), after the
    #: clamp of their terms identified (:data:`harness.registry.CONVENTIONS`; "none" for none).
    transform: Display | None = None
    clamp: str = "none"
    method: Identification | None = None
    shadows: list[ShadowFinding] = field(default_factory=list)

    @property
    def diagnosis(self) -> str:
        parts = [p for p in (self.problem, self.location) if p]
        if not parts and self.failures:
            parts = self.failures[:1]
        if not self.passed and self.problem is None and self.method is not None and not self.method.matches:
            parts.append(self.method.sentence)  # a failure that no pipeline explains: the nearest, honestly
        return "; ".join(parts + [self.display] if self.display else parts)

    @property
    def identified(self) -> str | None:
        """The candidate method the image matches (:mod:`harness.validate.methods`); None when it matches none
        (or none was tried)."""
        return self.method.best if self.method is not None and self.method.matches else None


def display_rounding(image: np.ndarray, display: Display | None = None) -> np.ndarray:
    """The largest error (H, W, 3) that rounding ``image`` (clipped to [0, 1]) to 8-bit sRGB can cause: half a
    level of the encoding, in linear units at each value; for a display quantised to linear levels, the larger
    of that and half its level (its own rounding, which the reference transformed alike may round the other way
    where the renderer's float32 value lies within rounding of a level's edge)."""
    from harness.imageio import srgb_decode, srgb_encode

    if display is not None and display.curve is not None:  # half a level of the stored values, as read back
        half_level = 0.5 / (2 ** (display.bits or 8) - 1)
        stored = display.stored(image)
        value = display.decode(stored)
        return np.maximum(np.abs(display.decode(stored + half_level) - value),
                          np.abs(display.decode(stored - half_level) - value))
    if display is not None and display.bits is not None and not display.srgb:
        return np.maximum(display_rounding(image), 0.5 * display.step)
    linear = np.clip(np.asarray(image, dtype=np.float64), 0.0, 1.0)
    encoded = srgb_encode(linear)
    half_level = 0.5 / 255.0
    return np.maximum(np.abs(srgb_decode(encoded + half_level) - linear),
                      np.abs(srgb_decode(encoded - half_level) - linear))


def default_thresholds(reference: Reference, ours: np.ndarray,
                       display: Display | None = None) -> list[tuple[str, str, float]]:
    """``rmse@mask <= BASELINE_FACTOR × rmse(ours) + floor`` on each non-empty :data:`DEFAULT_CHECK_MASKS`.

    ``floor`` is the RMS over the mask of :func:`display_rounding` of the reference: an error no 8-bit
    display shows, and what writing a correct image as PNG may add. ``ours`` is the harness rasterizer's
    image with the same shading mode.
    """
    from harness.metrics import compare

    masks = {k: reference.masks[k] for k in DEFAULT_CHECK_MASKS
             if k in reference.masks and reference.masks[k].any()}
    rounding = display_rounding(reference.rgb, display)
    baseline = compare(reference.rgb, ours, metrics=["rmse"], masks=masks)
    return [("rmse", k, BASELINE_FACTOR * baseline[k]["rmse"] + rms(rounding, mask))
            for k, mask in masks.items()]


def judge(image: np.ndarray, reference: Reference, ours: np.ndarray, *, other: Reference | None = None,
          thresholds: Sequence[tuple[str, str, float]] | None = None, ldr: bool = False,
          display: Display | None = None, scene=None, shading: str | None = None,
          require_method: bool = True, candidate_renders: PipelineRenders | None = None) -> Verdict:
    """Judge a test image against ``reference`` (thresholds) and ``other`` (reported only).

    Parameters
    ----------
    image
        The test image, linear RGB (H, W, 3).
    reference
        The reference the thresholds apply to.
    ours
        The harness rasterizer's image of the same scene and shading mode (calibrates the default thresholds
        and tells a flipped image from a wrongly shaded one).
    other
        A second reference (the analytic truth, say), compared with the same metrics and reported.
    thresholds
        ``(metric, mask, limit)`` as from :func:`harness.metrics.thresholds.parse_thresholds`; default
        :func:`default_thresholds`. A threshold on a mask this scene does not have (or has empty) is skipped.
    ldr
        The image came from an 8-bit sRGB file (PNG): compare it with the references and ours clipped to [0, 1]
        and quantised alike.
    display
        How the image was written (:class:`harness.validate.display.Display`: a range, a bit depth); default
        detected from the image (:func:`harness.validate.display.display_for`). The references and ours are
        transformed alike, and the reference's pixels outside the range form the mask ``clipped``.
    scene, shading
        The scene and the shading mode asked for: with both, the image's pipeline is identified
        (:func:`harness.validate.methods.identify`: its transfer curve completes ``display``, a clamp of the
        terms is applied to the references from their AOVs, and the thresholds judge the image through both)
        and, where the reference has shadow AOVs, its shadows checked
        (:func:`harness.validate.shadows.shadow_findings`).
    require_method
        A case whose image is made otherwise than the scene says (another method, model or convention) fails
        (False: it is reported only).
    candidate_renders
        Our images of the scene's pipelines (:class:`harness.validate.methods.PipelineRenders`), read and filled
        here: one per scene saves rendering them again for each shading mode.
    """
    from harness.metrics import compare
    from harness.metrics.thresholds import check_thresholds

    image = np.asarray(image, dtype=np.float64)
    height, width = reference.rgb.shape[:2]
    if image.ndim != 3 or image.shape[2] != 3:
        return Verdict(False, f"the image has shape {image.shape}, expected ({height}, {width}, 3)")
    if image.shape[:2] != (height, width):
        got_h, got_w = image.shape[:2]
        hint = " (width and height swapped)" if (got_h, got_w) == (width, height) else ""
        return Verdict(False, f"the image is {got_w}×{got_h}, expected {width}×{height}{hint}")
    bad = int(np.count_nonzero(~np.isfinite(image).all(axis=-1)))
    if bad:
        return Verdict(False, f"{bad} pixels are NaN or infinite")
    negative = (image < -NEGATIVE_TOLERANCE).any(axis=-1)
    if negative.any():  # a sum of non-negative terms: no rounding makes it negative
        return Verdict(False, f"{int(negative.sum())} pixels have negative values (down to {image.min():.3g}): "
                              "radiance is never negative")
    covered = reference.masks.get("covered", np.ones((height, width), dtype=bool))
    if display is None:
        display = display_for(image, ours, covered, png=ldr)
    problem = None
    if not image.any() and reference.rgb.any():
        problem = "the image is black"
    else:
        problem = orientation(image, display.apply(ours), rms(display_rounding(display.apply(reference.rgb), display)))
    method, clamp = None, "none"
    if problem is None and scene is not None and shading is not None:
        renders = candidate_renders if candidate_renders is not None else PipelineRenders(scene)
        method = _identify(image, reference, display, scene, shading, renders)
        display, clamp = method.display, method.pipeline.clamp
    refs = [r for r in (reference, other) if r is not None]
    scene_referred_ours = ours
    note = display.describe(reference.rgb)  # what the scene-referred reference reaches, before any clamp
    if clamp != "none":  # a clamp of the terms, where the model is evaluated: the references' from their AOVs
        refs = [clamped(r, clamp) for r in refs]
        ours = ours + (renders.image(method.pipeline)
                       - renders.image(dataclasses.replace(method.pipeline, clamp="none")))
    if not display.linear:
        ours = display.apply(ours)
        refs = [_displayed(r, display) for r in refs]
    reference = refs[0]
    thresholds = list(thresholds) if thresholds is not None else default_thresholds(reference, ours, display)
    present = {"all", *(k for k, mask in reference.masks.items() if mask.any())}
    usable = [t for t in thresholds if t[1] in present]
    metrics = list(dict.fromkeys(["rmse", *(t[0] for t in usable)]))
    verdict = Verdict(True, skipped=[f"{m}@{k}" for m, k, _ in thresholds if k not in present], display=note,
                      transform=None if display.linear else display, clamp=clamp, method=method, problem=problem)
    for ref in refs:
        masks = {k: v for k, v in ref.masks.items() if v.any()}
        for name, candidate in ((ref.geometry, image), (f"ours_{ref.geometry}", ours)):
            verdict.reports[name] = compare(ref.rgb, candidate, metrics=metrics, masks=masks)
    test_report = verdict.reports[reference.geometry]
    ours_report = verdict.reports[f"ours_{reference.geometry}"]
    verdict.checks = [Check(m, k, limit, test_report[k][m], ours_report[k][m]) for m, k, limit in usable]
    verdict.failures = check_thresholds(test_report, usable)
    for ref in refs[1:]:
        test_other, ours_other = (verdict.reports[g] for g in (ref.geometry, f"ours_{ref.geometry}"))
        for m, k, _ in usable:
            verdict.other[f"{m}@{k}"] = (test_other.get(k, {}).get(m), ours_other.get(k, {}).get(m))
    floor = rms(display_rounding(reference.rgb, display))
    if verdict.problem is None and scene is not None and shading is not None:
        from harness.metrics.masks import shadow_lights
        from harness.validate.shadows import shadow_findings

        if shadow_lights(reference.aovs):
            transform = None if display.linear else display.apply
            verdict.shadows = shadow_findings(image, reference.aovs, scene, shading, scene_referred_ours, transform)
            verdict.problem = next((f.problem for f in verdict.shadows if f.problem), None)
        if require_method and (method.contradicts or method.named):  # beside missing shadows: both are true
            verdict.problem = "; ".join(filter(None, [verdict.problem, method.sentence]))
    verdict.passed = not verdict.failures and verdict.problem is None
    if not verdict.passed and verdict.problem is None:
        verdict.location = locate(image, ours, reference, floor)
    return verdict


def shading_region(reference: Reference, display: Display) -> tuple[np.ndarray, float]:
    """Where shading decides, (H, W): inside the objects, off the pixels the display clipped; and the display's
    rounding there (RMS), what no comparison of shading can see."""
    mask = reference.masks.get("interior", reference.masks.get("covered"))
    if mask is None:
        mask = np.ones(reference.rgb.shape[:2], dtype=bool)
    mask = mask & ~display.clipped(reference.rgb)
    floor = rms(display_rounding(display.apply(reference.rgb), display), mask) if mask.any() else 0.0
    return mask, floor


def _identify(image, reference: Reference, display: Display, scene, shading: str, renders) -> Identification:
    """The renderer's pipeline (:func:`harness.validate.methods.identify`), over :func:`shading_region`."""
    from harness.validate.methods import identify

    mask, floor = shading_region(reference, display)
    return identify(image, scene, shading, mask, display=display, floor=floor, renders=renders)


def clamped(reference: Reference, clamp: str) -> Reference:
    """``reference`` with its terms clamped per pixel as ``clamp`` says (:data:`harness.registry.CONVENTIONS`)."""
    from harness.imageio import aov

    try:
        ambient, diffuse, specular = (aov(reference.aovs, term).astype(np.float64) for term in TERMS)
    except KeyError:  # no terms to clamp: judged as it is
        return reference
    lit = ambient + diffuse
    if clamp == "terms":
        rgb = np.clip(lit, 0.0, 1.0) + np.clip(specular, 0.0, 1.0)
    elif clamp == "diffuse":
        rgb = np.clip(lit, 0.0, 1.0) + specular
    else:
        rgb = np.clip(lit + specular, 0.0, 1.0)
    return Reference(rgb, reference.aovs, reference.path, reference.geometry, reference.masks)


def _displayed(reference: Reference, display: Display) -> Reference:
    """``reference`` as ``display`` shows it, with the mask ``clipped`` of its pixels outside the range."""
    masks = dict(reference.masks)
    masks["clipped"] = display.clipped(reference.rgb)
    return Reference(display.apply(reference.rgb), reference.aovs, reference.path, reference.geometry, masks)
