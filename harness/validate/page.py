"""The page of a validate run: ``index.html`` beside ``validate.json``, built with :mod:`harness.report`.

A summary table (every case: verdict, the method identified and the factors that deviate, the diagnosis, each
check against its threshold) and a section per case with the viewer (:mod:`harness.report.viewer`) over the
reference as judged, the renderer's image and our render of the method identified (and of the method asked,
where they differ: the contrast of "matches Phong far better than Gouraud"), with the reference's AOVs and
masks, those the diagnosis names first (the shadow of a light whose shadow is missing, the highlight whose
check failed, ...), so that a user sees the very pixels.

:func:`write_case_viewer` runs while a case's images are in memory (the runner keeps no image after its case);
:func:`write_page` then writes the page from the cases.
"""

from __future__ import annotations

import re
from collections.abc import Collection, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from harness.report import scene_id
from harness.validate.diagnose import LOCATION_MASKS

if TYPE_CHECKING:
    from harness.validate.judge import Verdict
    from harness.validate.methods import PipelineRenders
    from harness.validate.references import Reference
    from harness.validate.runner import Case

#: The viewer's label of the renderer's image (the layer a user compares with the others).
RENDERER_LAYER = "renderer"
#: The method cells of a case whose image was not identified (it crashed, is flipped, black, ...).
NOT_IDENTIFIED = "not identified"


def case_title(scene: str, shading: str) -> str:
    return f"{scene} {shading}"


def viewer_key(scene: str, shading: str, taken: set[str]) -> str:
    """A viewer key for the case, not in ``taken`` (and added to it): its scene and shading, each character a key
    may not hold turned into ``_``, numbered where two cases would otherwise share it."""
    key = re.sub(r"[^A-Za-z0-9_-]", "_", f"{scene}-{shading}").lstrip("_-") or "case"
    unique = next(f"{key}-{n}" for n in range(2, len(taken) + 3) if f"{key}-{n}" not in taken) if key in taken else key
    taken.add(unique)
    return unique


def write_case_viewer(out_dir: Path, key: str, image: np.ndarray, reference: Reference, verdict: Verdict,
                      ours: np.ndarray, renders: PipelineRenders | None) -> dict[str, Any]:
    """Write the viewer data of one judged case (:func:`harness.report.viewer.write_viewer_data`) and return
    its spec.

    ``reference`` is the one the thresholds applied to (scene-referred, as loaded), ``ours`` the harness
    rasterizer's scene-referred image of the asked mode, ``renders`` our pipelines' images (identification).
    """
    from harness.metrics import error_map
    from harness.report.viewer import write_viewer_data
    from harness.validate.judge import clamped

    judged = clamped(reference, verdict.clamp).rgb if verdict.clamp != "none" else reference.rgb
    display = verdict.transform
    if display is not None:
        judged = display.apply(judged)
    as_judged = display is not None or verdict.clamp != "none"
    layers = {f"reference ({reference.geometry}{', as judged' if as_judged else ''})": judged,
              RENDERER_LAYER: image}
    layers.update(_our_layers(verdict, ours, renders))
    # FLIP of the renderer's image and of ours against the reference as judged (the viewer's first layer); none
    # for an image with NaN or inf, which FLIP cannot weigh (the viewer's own |Δ| shows where they are).
    flip_maps = {label: {"flip": error_map(judged, layer, "flip")} for label, layer in list(layers.items())[1:]
                 if np.isfinite(layer).all() and np.isfinite(judged).all()}
    if as_judged:
        layers[f"reference ({reference.geometry}, scene-referred)"] = reference.rgb
    masks = dict(reference.masks)
    if display is not None:
        masks["clipped"] = display.clipped(reference.rgb)
    masks = {name: mask for name, mask in masks.items() if mask.any()}  # an empty mask shows no pixel
    first = diagnosis_masks(verdict, masks)
    ordered = {name: masks[name] for name in [*first, *(n for n in masks if n not in first)]}
    return write_viewer_data(out_dir, key, layers, aovs=reference.aovs, masks=ordered, error_maps=flip_maps)


def _our_layers(verdict: Verdict, ours: np.ndarray, renders: PipelineRenders | None) -> dict[str, np.ndarray]:
    """Our render of the method identified and, where it differs, of the asked method made as the scene says,
    each through the display it was compared through; without an identification, ours of the asked mode."""
    method = verdict.method
    if method is None or renders is None:
        shown = verdict.transform.apply(ours) if verdict.transform is not None else ours
        return {"ours": shown}
    from dataclasses import replace

    layers = {f"ours: {method.best}": method.display.apply(renders.image(method.pipeline))}
    if method.asked_pipeline is not None and method.asked_best != method.best:
        plain = replace(method.display, curve=None, gamma=None)
        layers[f"ours: {method.asked_best}"] = plain.apply(renders.image(method.asked_pipeline))
    return layers


def diagnosis_masks(verdict: Verdict, present: Collection[str]) -> list[str]:
    """The masks the diagnosis is about, in its order: each light's shadow found wrong, each mask whose check
    failed, where the failure was located, the pixels the display clipped; only those ``present`` (the names
    of the case's non-empty masks)."""
    names = [f"shadow_{finding.light}" for finding in verdict.shadows if finding.problem]
    names += [check.mask for check in verdict.checks if not check.passed]
    if verdict.location in LOCATION_MASKS:
        names.append(LOCATION_MASKS[verdict.location])
    if verdict.transform is not None:
        names.append("clipped")
    return [name for name in dict.fromkeys(names) if name in present]


def write_page(out_dir: str | Path, cases: Sequence[Case], command: str, against: str) -> Path:
    """Write ``out_dir/index.html`` for a validate run's ``cases`` (module docstring); returns its path."""
    from harness.report import write_report

    out_dir = Path(out_dir)
    passed = sum(case.passed for case in cases)
    model = {
        "title": f"harness validate: {passed} of {len(cases)} passed",
        "subtitle": command,
        "generated": datetime.now(UTC).isoformat(timespec="seconds"),
        "intro": (f"Each case is one scene in one shading mode, judged against the {against} reference. In a "
                  "case's viewer, flip between the renderer's image, ours and the reference (click or F), "
                  "zoom to pixels, read out their linear values, and choose an error view and a mask: the "
                  "masks the diagnosis is about come first in the list."),
        "summary": _summary(cases),
        "scenes_title": "Cases",
        "scenes": [_case_section(case, out_dir) for case in cases],
    }
    return write_report(out_dir, model)


def _summary(cases: Sequence[Case]) -> dict[str, Any]:
    keys = list(dict.fromkeys(c.key for case in cases if case.verdict for c in case.verdict.checks))
    columns = ["case", "verdict", "method (identified)", "factors", "diagnosis"]
    for key in keys:
        columns += [key, f"{key} limit"]
    rows = []
    for case in cases:
        method = case.verdict.method if case.verdict else None
        checks = {c.key: c for c in case.verdict.checks} if case.verdict else {}
        row = [case_title(case.scene, case.shading), "PASS" if case.passed else "FAIL", _method_words(case),
               _factor_words(method) if method else NOT_IDENTIFIED, case.diagnosis or None]
        for key in keys:
            check = checks.get(key)
            row += [check.value if check else None, check.limit if check else None]
        rows.append(row)
    return {"columns": columns, "rows": rows,
            "links": [scene_id(case_title(case.scene, case.shading)) for case in cases],
            "caption": "Each check's value is the renderer's, against the threshold beside it; a case's row links "
                       "to its viewer."}


def _method_words(case: Case) -> str:
    method = case.verdict.method if case.verdict else None
    if method is None:
        return NOT_IDENTIFIED
    return method.best if method.matches else f"none (nearest: {method.best})"


def _factor_words(method) -> str:
    """The factors that deviate from the scene's, ``factor: value``."""
    return "; ".join(f"{factor}: {value}" for factor, value in method.conventions.items()) or "as the scene says"


def _case_section(case: Case, out_dir: Path) -> dict[str, Any]:
    verdict = case.verdict
    section: dict[str, Any] = {"name": case_title(case.scene, case.shading),
                               "description": f"{'PASS' if case.passed else 'FAIL'}: {case.diagnosis or 'as expected'}"}
    text = []
    if verdict is not None and verdict.method is not None and verdict.method.sentence not in case.diagnosis:
        text.append(f"Method: {verdict.method.sentence}.")
    if case.viewer and verdict is not None:
        masks = diagnosis_masks(verdict, case.viewer["masks"])
        if masks:
            text.append(f"The masks the diagnosis is about: {', '.join(masks)} (choose one under 'mask').")
    text.append(f"Command: {' '.join(case.argv)} ({case.seconds:.2f} s).")
    if case.stderr_tail:
        text.append(f"Last lines of its stderr: {case.stderr_tail}")
    section["text"] = "\n\n".join(text)
    if verdict is not None and verdict.checks:
        section["tables"] = [{
            "title": "Checks", "columns": ["check", "renderer", "ours", "limit", "passed"],
            "rows": [[c.key, c.value, c.ours, c.limit, c.passed] for c in verdict.checks]}]
    files = {name: Path(path) for name, path in case.files.items()}
    reference = next((files[n] for n in files if n.startswith("reference_") and not n.endswith("_displayed")), None)
    if reference is not None:  # a failed case's maps: previews linked to their EXRs
        section["reference"] = _images(reference, out_dir)
        section["renders"] = [{"label": label, **_images(files[name], out_dir)}
                              for label, name in ((RENDERER_LAYER, "test"), (f"ours ({case.shading})", "ours"))
                              if name in files]
    if case.viewer:
        section["viewer"] = case.viewer
    return section


def _images(png: Path, out_dir: Path) -> dict[str, str]:
    relative = png.resolve().relative_to(out_dir.resolve()).as_posix()
    images = {"png": relative}
    if png.with_suffix(".exr").is_file():
        images["exr"] = relative[: -len(".png")] + ".exr"
    return images
