"""Validate any renderer's flat / Gouraud / Phong images against the references, through a command line.

``harness validate --cmd "RENDERER {scene} {out} --shading {shading}"`` exports every scene
(:mod:`harness.export`), runs the command once per scene and shading mode, reads the image it wrote at
``{out}`` (EXR, PNG or ``.npy``) and judges it (:func:`judge`):

- against the Mitsuba reference of the *same mesh* (``geometry="mesh"``: the exported triangles and vertex
  normals, Phong-shaded per pixel) and against the analytic truth (``geometry="analytic"``); both are
  reported, the thresholds apply to one of them (``against``, the same-mesh one by default);
- next to the harness's own rasterizer with the same shading mode (``ours``), which shows what the shading
  method itself costs. Default thresholds (no ``--fail-above``): on each of :data:`DEFAULT_CHECK_MASKS`,
  ``rmse <= BASELINE_FACTOR × ours + display floor`` (:func:`default_thresholds`);
- for what the metrics do not say: a crash (exit status and the last lines of stderr), a timeout, a missing,
  unreadable or wrongly sized image, NaNs, a black image, and an image that is upside down, mirrored
  left-right or both (:data:`ORIENTATIONS`): it is much closer to ours once flipped back. The failure is
  named, and located (:func:`locate`): in the highlight, at the silhouettes, on the background or across
  the shading.

Placeholders of ``--cmd`` (:data:`PLACEHOLDERS`): ``{scene}`` the exported ``scene.json``, ``{scene_dir}`` its
folder, ``{out}`` the image to write, ``{shading}``, ``{width}``, ``{height}``, ``{name}`` (the scene's name),
``{python}`` the Python interpreter running the harness;
``{{`` and ``}}`` are literal braces. The command is split like a shell would (:func:`shlex.split`) and run
without a shell, in its own process group, which a timeout kills entirely.

References come from a reference set (``--refs DIR``, built by ``harness refs build --geometry both``) or are
rendered with Mitsuba once and cached by scene content (:func:`load_reference`, ``--cache``).
"""

from __future__ import annotations

import json
import os
import re
import shlex
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.errors import UserError
from harness.paths import check_output_dir, check_output_file, safe_name
from harness.vocabulary import GEOMETRIES, SHADINGS
from harness.vocabulary import IMAGE_FORMATS as OUTPUT_FORMATS

PLACEHOLDERS = ("scene", "scene_dir", "out", "shading", "width", "height", "name", "python")
#: Where references are cached when neither ``cache_dir`` nor ``$HARNESS_CACHE`` says otherwise.
DEFAULT_CACHE = ".harness-cache"
CACHE_ENV = "HARNESS_CACHE"
#: The masks that default thresholds check: the silhouette band is left out because coverage of the
#: pixels an edge passes within a rounding error of is decided differently by every rasterizer (GPUs
#: snap vertices to 1/256 pixel), and a single such pixel outweighs all shading differences.
DEFAULT_CHECK_MASKS = ("interior", "highlight")
#: A correct implementation of a shading method may differ from ours in its free choices (perspective-
#: correct or screen-space interpolation, where flat shading evaluates the model, float32 arithmetic);
#: twice our error leaves room for those. In Phong mode, whose own error is small, shading mistakes such as
#: a wrong n exceed it many times over; in flat and Gouraud mode, whose own error is large, only gross
#: ones do (which is why reflected images are recognised separately, by ORIENTATION_GAIN).
BASELINE_FACTOR = 2.0
#: A flipped or mirrored image is named as such when flipping it back at least halves its difference from
#: ours: a shading mistake is not halved by a reflection, and a scene symmetric under the reflection
#: changes too little for the rule to fire.
ORIENTATION_GAIN = 0.5
#: Orientation name -> the reflection that undoes it (applied to an (H, W, 3) image).
ORIENTATIONS = {
    "mirrored left-right": lambda image: image[:, ::-1],
    "upside down": lambda image: image[::-1],
    "rotated by 180° (upside down and mirrored)": lambda image: image[::-1, ::-1],
}
#: A failure is located in a region when at least this share of the squared difference from ours lies there.
LOCATE_SHARE = 0.5
#: The specular lobe of the reference: pixels whose specular term is at least this fraction of its peak
#: (where a wrong ks, n or reflection vector shows first).
LOBE_FRACTION = 0.01
#: Lines of the renderer's stderr shown for a crash.
STDERR_TAIL = 8
DEFAULT_TIMEOUT = 120.0


# -- references ----------------------------------------------------------------------------------------------

@dataclass
class Reference:
    """A reference image: linear RGB (H, W, 3) float64, its AOV channels, the file it lives in."""

    rgb: np.ndarray
    aovs: dict[str, np.ndarray]
    path: Path
    geometry: str
    _masks: dict | None = field(default=None, repr=False)

    @property
    def masks(self) -> dict[str, np.ndarray]:
        """:func:`harness.metrics.standard_masks` of the AOVs."""
        if self._masks is None:
            from harness.metrics import standard_masks

            self._masks = standard_masks(self.aovs)
        return self._masks


def cache_dir_default() -> Path:
    """``$HARNESS_CACHE`` or ``./.harness-cache``."""
    return Path(os.environ.get(CACHE_ENV) or DEFAULT_CACHE)


def cache_path(scene, geometry: str, cache_dir: str | Path | None = None) -> Path:
    """Where :func:`load_reference` keeps the reference of ``scene``: named by its content hash."""
    name = f"{safe_name(scene.name)}@{geometry}-{scene.content_hash()[:16]}.exr"
    return Path(cache_dir or cache_dir_default()) / name


def load_reference(scene, geometry: str = "mesh", *, cache_dir: str | Path | None = None,
                   refs_dir: str | Path | None = None, regenerate: bool = False) -> Reference:
    """The Mitsuba reference of ``scene``: from a reference set, from the cache, or rendered now (and cached).

    Parameters
    ----------
    scene
        The scene model (its camera's resolution is the reference's).
    geometry : {"mesh", "analytic"}
        The rasterizer's triangles (the same mesh a renderer gets from the export) or the exact shapes.
    cache_dir
        The cache folder (default :func:`cache_dir_default`). A cached file is used when it is readable; its
        name carries the scene's content hash, so an edited scene never meets a stale reference.
    refs_dir
        A reference set (``harness refs build --geometry both``) to take the reference from instead.
    regenerate
        Render again even when cached.

    Raises
    ------
    ValueError
        For an unknown ``geometry``.
    harness.errors.UserError
        When ``refs_dir`` lacks the item or holds it for another version (or resolution) of the scene.
    """
    if geometry not in GEOMETRIES:
        raise ValueError(f"geometry: must be one of {GEOMETRIES}, got {geometry!r}")
    from harness.imageio import read_image

    if refs_dir is not None:
        path = _reference_set_item(scene, geometry, Path(refs_dir))
        rgb, aovs = read_image(path)
        return Reference(rgb, aovs, path, geometry)
    path = cache_path(scene, geometry, cache_dir)
    if path.is_file() and not regenerate:
        try:
            rgb, aovs = read_image(path)
            return Reference(rgb, aovs, path, geometry)
        except UserError:  # a damaged cache entry is rendered again
            pass
    from harness.imageio import write_exr_image
    from harness.mitsuba.render import render_scene

    result = render_scene(scene, geometry=geometry)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_exr_image(path, result.rgb, result.aovs, metadata={"scene_hash": scene.content_hash(),
                                                             "geometry": geometry, "variant": result.variant})
    rgb, aovs = read_image(path)  # exactly what a later cached read gives
    return Reference(rgb, aovs, path, geometry)


def _reference_set_item(scene, geometry: str, refs_dir: Path) -> Path:
    from harness.refs import MANIFEST, Item

    key = Item(str(scene.file), "analytic" if geometry == "analytic" else "mesh").key
    rebuild = f"`harness refs build {scene.file} --geometry both --out {refs_dir}`"
    try:
        items = json.loads((refs_dir / MANIFEST).read_text())["items"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise UserError(f"--refs {refs_dir}: no readable reference-set manifest ({exc}); build it with "
                        f"{rebuild}") from None
    record = items.get(key)
    if not isinstance(record, dict):
        raise UserError(f"--refs {refs_dir}: no item {key!r}; build it with {rebuild}")
    if record.get("scene_hash") != scene.content_hash():
        raise UserError(f"--refs {refs_dir}: item {key!r} was rendered from another version of {scene.file} "
                        f"(or at another --size); rebuild it with {rebuild}")
    return refs_dir / f"{key}.exr"


# -- judging one image ---------------------------------------------------------------------------------------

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

    @property
    def diagnosis(self) -> str:
        parts = [p for p in (self.problem, self.location) if p]
        if not parts and self.failures:
            parts = self.failures[:1]
        return "; ".join(parts)


def display_rounding(image: np.ndarray) -> np.ndarray:
    """The largest error (H, W, 3) that rounding ``image`` (clipped to [0, 1]) to 8-bit sRGB can cause: half a
    level of the encoding, in linear units at each value."""
    from harness.imageio import srgb_decode, srgb_encode

    linear = np.clip(np.asarray(image, dtype=np.float64), 0.0, 1.0)
    encoded = srgb_encode(linear)
    half_level = 0.5 / 255.0
    return np.maximum(np.abs(srgb_decode(encoded + half_level) - linear),
                      np.abs(srgb_decode(encoded - half_level) - linear))


def _rms(values: np.ndarray, mask: np.ndarray | None = None) -> float:
    selected = values if mask is None else values[mask]
    return float(np.sqrt(np.mean(np.square(selected, dtype=np.float64))))


def default_thresholds(reference: Reference, ours: np.ndarray) -> list[tuple[str, str, float]]:
    """``rmse@mask <= BASELINE_FACTOR × rmse(ours) + floor`` on each non-empty :data:`DEFAULT_CHECK_MASKS`.

    ``floor`` is the RMS over the mask of :func:`display_rounding` of the reference: an error no 8-bit
    display shows, and what writing a correct image as PNG may add. ``ours`` is the harness rasterizer's
    image with the same shading mode.
    """
    from harness.metrics import compare

    masks = {k: reference.masks[k] for k in DEFAULT_CHECK_MASKS
             if k in reference.masks and reference.masks[k].any()}
    rounding = display_rounding(reference.rgb)
    baseline = compare(reference.rgb, ours, metrics=["rmse"], masks=masks)
    return [("rmse", k, BASELINE_FACTOR * baseline[k]["rmse"] + _rms(rounding, mask))
            for k, mask in masks.items()]


def _luminance(image: np.ndarray) -> np.ndarray:
    from harness.metrics._core import luminance

    return luminance(image)


def _rmse(a: np.ndarray, b: np.ndarray) -> float:
    return _rms(np.asarray(a, dtype=np.float64) - b)


def orientation(image: np.ndarray, ours: np.ndarray, floor: float) -> str | None:
    """The name of the reflection (:data:`ORIENTATIONS`) the image suffers from, or None.

    It is the reflection that, undone, brings the image closest to ours, provided that this at least halves
    the difference (:data:`ORIENTATION_GAIN`) and gains more than ``floor`` (a display's rounding).
    """
    as_is = _rmse(image, ours)
    name, best = min(((n, _rmse(undo(image), ours)) for n, undo in ORIENTATIONS.items()), key=lambda t: t[1])
    return name if best <= ORIENTATION_GAIN * as_is and as_is - best > floor else None


def locate(image: np.ndarray, ours: np.ndarray, reference: Reference, floor: float = 0.0) -> str | None:
    """Where the image differs from ours: the region holding :data:`LOCATE_SHARE` of the squared difference.

    Regions: the reference's specular lobe (specular term >= :data:`LOBE_FRACTION` of its peak), the
    silhouette band, the background; otherwise the difference is spread over the shading. None when the image
    is no further from ours than ``floor`` (RMS), so that there is nothing to locate.
    """
    from harness.imageio import aov

    if _rmse(image, ours) <= floor:
        return None
    squared = (_luminance(image) - _luminance(ours)) ** 2
    total = squared.sum()
    regions = {}
    try:
        specular = _luminance(aov(reference.aovs, "specular"))
        if specular.max() > 0:
            regions["in the highlight (the specular term: ks, n, R = 2(N·L)N − L, V)"] = (
                specular >= LOBE_FRACTION * specular.max())
    except KeyError:
        pass
    masks = reference.masks
    if "silhouette_band" in masks:
        regions["at the silhouettes (coverage: framing, pixel centres, near plane)"] = (
            masks["silhouette_band"])
    if "background" in masks:
        regions["on the background (it must be black; or the geometry is misplaced)"] = masks["background"]
    for name, region in regions.items():
        if squared[region].sum() >= LOCATE_SHARE * total:
            return name
    return "across the shading (ambient / diffuse terms, normals, lights)"


def judge(image: np.ndarray, reference: Reference, ours: np.ndarray, *, other: Reference | None = None,
          thresholds: Sequence[tuple[str, str, float]] | None = None, ldr: bool = False) -> Verdict:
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
        ``(metric, mask, limit)`` as from :func:`harness.cli.parse_thresholds`; default
        :func:`default_thresholds`. A threshold on a mask this scene does not have (or has empty) is skipped.
    ldr
        The image came from an 8-bit file (PNG): compare it with the references and ours clipped to [0, 1].
    """
    from harness.cli import check_thresholds
    from harness.metrics import compare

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
    refs = [r for r in (reference, other) if r is not None]
    if ldr:
        ours = np.clip(ours, 0.0, 1.0)
        refs = [Reference(np.clip(r.rgb, 0.0, 1.0), r.aovs, r.path, r.geometry, r._masks) for r in refs]
        reference = refs[0]
    thresholds = list(thresholds) if thresholds is not None else default_thresholds(reference, ours)
    present = {"all", *(k for k, mask in reference.masks.items() if mask.any())}
    usable = [t for t in thresholds if t[1] in present]
    metrics = list(dict.fromkeys(["rmse", *(t[0] for t in usable)]))
    verdict = Verdict(True, skipped=[f"{m}@{k}" for m, k, _ in thresholds if k not in present])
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
    floor = _rms(display_rounding(reference.rgb))
    if not image.any() and reference.rgb.any():
        verdict.problem = "the image is black"
    else:
        verdict.problem = orientation(image, ours, floor)
    verdict.passed = not verdict.failures and verdict.problem is None
    if not verdict.passed and verdict.problem is None:
        verdict.location = locate(image, ours, reference, floor)
    return verdict


# -- running a renderer --------------------------------------------------------------------------------------

@dataclass
class Run:
    """What became of one command: its exit status (None: timed out or never started) and where it wrote."""

    argv: list[str]
    returncode: int | None
    seconds: float
    stdout: Path
    stderr: Path
    timed_out: bool = False
    start_error: str | None = None

    def stderr_tail(self, lines: int = STDERR_TAIL) -> str:
        try:
            text = self.stderr.read_text(errors="replace")
        except OSError:
            return ""
        return "\n".join(text.rstrip().splitlines()[-lines:])


def check_command(template: str, shadings: Sequence[str]) -> list[str]:
    """Split ``--cmd`` into arguments and check its placeholders.

    Raises
    ------
    harness.errors.UserError
        For an empty command, unbalanced quotes, an unknown placeholder, no ``{out}``, or no ``{shading}``
        while more than one shading mode is asked for.
    """
    try:
        argv = shlex.split(template)
    except ValueError as exc:
        raise UserError(f"--cmd: cannot split {template!r}: {exc}") from None
    if not argv:
        raise UserError("--cmd: empty command")
    used = set()
    for arg in argv:
        for name in re.findall(r"\{([^{}]*)\}", arg.replace("{{", "").replace("}}", "")):
            if name not in PLACEHOLDERS:
                raise UserError(f"--cmd: unknown placeholder {{{name}}}; known: "
                                f"{', '.join('{' + p + '}' for p in PLACEHOLDERS)}")
            used.add(name)
    if "out" not in used:
        raise UserError("--cmd: needs {out}, the image file the renderer must write")
    if len(shadings) > 1 and "shading" not in used:
        raise UserError(f"--cmd: has no {{shading}}, so it would render the same image for "
                        f"{', '.join(shadings)}; add {{shading}} or choose one mode with --shading")
    return argv


def run_command(argv: Sequence[str], values: dict[str, str], case_dir: Path, timeout: float) -> Run:
    """Run the renderer with the placeholders filled in; its stdout and stderr go to files in ``case_dir``."""
    filled = [arg.format_map(values) for arg in argv]
    stdout, stderr = case_dir / "stdout.txt", case_dir / "stderr.txt"
    start = time.perf_counter()
    with open(stdout, "wb") as out, open(stderr, "wb") as err:
        try:
            process = subprocess.Popen(filled, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                       start_new_session=True)
        except OSError as exc:
            problem = f"could not start {filled[0]!r}: {exc.strerror}"
            return Run(filled, None, 0.0, stdout, stderr, start_error=problem)
        try:
            returncode = process.wait(timeout=timeout)
            timed_out = False
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)  # the whole group: a wrapper's children too
            process.wait()
            returncode, timed_out = None, True
    return Run(filled, returncode, time.perf_counter() - start, stdout, stderr, timed_out=timed_out)


def _exit_description(code: int) -> str:
    if code < 0:
        try:
            return f"was killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"was killed by signal {-code}"
    return f"exited with status {code}"


def read_output(path: Path) -> tuple[np.ndarray | None, Path | None, str | None]:
    """The image the renderer wrote at ``path`` or, failing that, next to it in another accepted format.

    Returns ``(image, file read, problem)``; ``image`` is None when there is a problem.
    """
    from harness.imageio import read_image

    candidates = [path] + [path.with_suffix(f".{ext}") for ext in OUTPUT_FORMATS if f".{ext}" != path.suffix]
    found = next((p for p in candidates if p.is_file()), None)
    if found is None:
        return None, None, f"wrote no image at {path}"
    try:
        image, _ = read_image(found)
    except UserError as exc:
        return None, found, f"unreadable image: {exc}"
    return image, found, None


# -- the whole validation ------------------------------------------------------------------------------------

@dataclass
class Case:
    """One scene in one shading mode, and the command line that rendered it."""

    scene: str
    shading: str
    passed: bool
    diagnosis: str
    seconds: float
    case_dir: Path
    argv: list[str]
    output: Path | None = None
    verdict: Verdict | None = None
    stderr_tail: str = ""
    files: dict[str, str] = field(default_factory=dict)
    references: dict[str, str] = field(default_factory=dict)

    def to_json(self) -> dict:
        out = {"scene": self.scene, "shading": self.shading, "passed": self.passed,
               "diagnosis": self.diagnosis, "seconds": round(self.seconds, 4), "case_dir": str(self.case_dir),
               "output": str(self.output) if self.output else None, "stderr_tail": self.stderr_tail,
               "files": self.files, "references": self.references, "argv": self.argv}
        if self.verdict is not None:
            v = self.verdict
            out.update(problem=v.problem, location=v.location, failures=v.failures, skipped=v.skipped,
                       checks=[{"check": c.key, "value": c.value, "ours": c.ours, "limit": c.limit}
                               for c in v.checks],
                       other={k: {"value": a, "ours": b} for k, (a, b) in v.other.items()},
                       reports=v.reports)
        return out


def _write_failure_maps(case_dir: Path, image: np.ndarray, reference: Reference, ours: np.ndarray) -> dict:
    """Reference, test and ours as EXR + PNG, and the error maps of test against the reference."""
    from harness.imageio import write_exr_image, write_png_preview
    from harness.metrics import write_error_maps

    files = {}
    for name, rgb in ((f"reference_{reference.geometry}", reference.rgb), ("test", image), ("ours", ours)):
        write_exr_image(case_dir / f"{name}.exr", rgb.astype(np.float32))
        write_png_preview(case_dir / f"{name}.png", rgb)
        files[name] = str(case_dir / f"{name}.png")
    maps = write_error_maps(case_dir, f"test_vs_{reference.geometry}", reference.rgb, image)
    files.update({f"error_{kind}": str(paths["png"]) for kind, paths in maps.items()})
    return files


def validate(command: str, scenes: Sequence, *, shadings: Sequence[str] = SHADINGS, out_dir: str | Path,
             thresholds: Sequence[tuple[str, str, float]] | None = None, against: str = "mesh",
             timeout: float = DEFAULT_TIMEOUT, refs_dir: str | Path | None = None,
             cache_dir: str | Path | None = None, size: tuple[int, int] | None = None,
             output_format: str = "exr", progress=None) -> list[Case]:
    """Run ``command`` for every scene and shading mode and judge each image (module docstring).

    Parameters
    ----------
    command
        The renderer's command line with placeholders (:data:`PLACEHOLDERS`).
    scenes
        Scene files, canonical scene names, or Scene objects.
    shadings
        Modes among :data:`SHADINGS`.
    out_dir
        Folder for the exported scenes (``scenes/NAME/``), each case's output, logs and, on failure, the
        reference, test and error maps (``cases/NAME-SHADING/``), and ``validate.json``.
    thresholds
        ``(metric, mask, limit)``; default :func:`default_thresholds` per case.
    against : {"mesh", "analytic"}
        The reference the thresholds apply to; the other one is reported.
    timeout
        Seconds each run may take.
    refs_dir, cache_dir
        Where references come from (:func:`load_reference`).
    size
        (width, height) overriding every scene's resolution.
    output_format : {"exr", "png", "npy"}
        The extension of ``{out}``.
    progress
        ``progress(case)`` after each case.

    Raises
    ------
    harness.errors.UserError
        For bad arguments (command, shading, scenes, format, timeout), before anything runs.
    """
    from harness.export import export_scene
    from harness.raster import render
    from harness.scene.catalog import resolve_scene, with_size

    argv = check_command(command, shadings)
    unknown = [s for s in shadings if s not in SHADINGS]
    if unknown or not shadings:
        raise UserError(f"--shading: choose from {', '.join(SHADINGS)}, got {', '.join(unknown) or 'none'}")
    if against not in GEOMETRIES:
        raise UserError(f"--against: choose from {', '.join(GEOMETRIES)}, got {against!r}")
    if output_format not in OUTPUT_FORMATS:
        raise UserError(f"--output-format: choose from {', '.join(OUTPUT_FORMATS)}, got {output_format!r}")
    if not timeout > 0:
        raise UserError(f"--timeout: must be a positive number of seconds, got {timeout}")
    loaded = [with_size(resolve_scene(s), size) for s in scenes]
    names = [scene.name for scene in loaded]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate:
        raise UserError(f"--scenes: two scenes are named {duplicate!r}; their outputs would collide")
    out = Path(out_dir)
    # Every reference before the first run: a reference set that lacks one is a usage error, found up front.
    references = [{g: load_reference(scene, g, cache_dir=cache_dir, refs_dir=refs_dir) for g in GEOMETRIES}
                  for scene in loaded]
    cases: list[Case] = []
    for scene, refs in zip(loaded, references, strict=True):
        scene_json = export_scene(scene, out / "scenes" / safe_name(scene.name))
        for shading in shadings:
            ours = render(scene, shading=shading).rgb.astype(np.float64)
            case = _run_case(argv, scene, scene_json, shading, out, refs, against, ours, thresholds, timeout,
                             output_format)
            cases.append(case)
            if progress:
                progress(case)
    from harness.jsonio import write_json

    write_json(out / "validate.json", {"command": command, "cases": [c.to_json() for c in cases]})
    return cases


def _run_case(argv, scene, scene_json: Path, shading: str, out: Path, refs: dict[str, Reference],
              against: str, ours: np.ndarray, thresholds, timeout: float, output_format: str) -> Case:
    case_dir = out / "cases" / f"{safe_name(scene.name)}-{shading}"
    case_dir.mkdir(parents=True, exist_ok=True)
    target = case_dir / f"render.{output_format}"
    for stale in case_dir.iterdir():  # an image left by an earlier run must not pass for this one's
        if stale.is_file():
            stale.unlink()
    values = {"scene": str(scene_json), "scene_dir": str(scene_json.parent), "out": str(target),
              "shading": shading, "width": str(scene.camera.width), "height": str(scene.camera.height),
              "name": scene.name, "python": sys.executable}
    run = run_command(argv, values, case_dir, timeout)

    def failed(diagnosis: str, **extra) -> Case:
        return Case(scene.name, shading, False, diagnosis, run.seconds, case_dir, run.argv, **extra)

    if run.start_error:
        return failed(run.start_error)
    if run.timed_out:
        return failed(f"timed out after {timeout:g} s", stderr_tail=run.stderr_tail())
    if run.returncode != 0:
        tail = run.stderr_tail()
        last_line = f": {tail.splitlines()[-1]}" if tail else " (no stderr)"
        return failed(f"the renderer {_exit_description(run.returncode)}{last_line}", stderr_tail=tail)
    image, found, problem = read_output(target)
    if problem:
        return failed(problem, output=found, stderr_tail=run.stderr_tail())
    other = "analytic" if against == "mesh" else "mesh"
    verdict = judge(image, refs[against], ours, other=refs[other], thresholds=thresholds,
                    ldr=found.suffix.lower() == ".png")
    case = Case(scene.name, shading, verdict.passed, verdict.diagnosis, run.seconds, case_dir, run.argv,
                output=found, verdict=verdict, references={g: str(r.path) for g, r in refs.items()})
    if not verdict.passed and verdict.reports:
        case.files = _write_failure_maps(case_dir, image, refs[against], ours)
    return case


# -- reporting -----------------------------------------------------------------------------------------------

def _fmt(value) -> str:
    return "–" if value is None else f"{value:.4g}"


def table_rows(cases: Sequence[Case], against: str = "mesh") -> tuple[list[str], list[list[str]]]:
    """Columns and rows of the pass/fail table: per check, the value against the ``against`` reference (with
    ours and the limit) and against the other one (with ours)."""
    other = next(g for g in GEOMETRIES if g != against)
    keys = list(dict.fromkeys(c.key for case in cases if case.verdict for c in case.verdict.checks))
    columns = ["scene", "shading", "result"]
    for key in keys:
        columns += [f"{key} vs {against} (ours, limit)", f"{key} vs {other} (ours)"]
    columns.append("diagnosis")
    rows = []
    for case in cases:
        row = [case.scene, case.shading, "PASS" if case.passed else "FAIL"]
        checks = {c.key: c for c in case.verdict.checks} if case.verdict else {}
        against_other = case.verdict.other if case.verdict else {}
        for key in keys:
            c = checks.get(key)
            row.append(f"{_fmt(c.value)} ({_fmt(c.ours)}, {c.limit:.4g})" if c else "–")
            value, ours = against_other.get(key, (None, None))
            row.append(f"{_fmt(value)} ({_fmt(ours)})" if key in against_other else "–")
        row.append(case.diagnosis)
        rows.append(row)
    return columns, rows


def write_junit(path: str | Path, cases: Sequence[Case], command: str) -> None:
    """JUnit XML: a ``testcase`` per scene and shading mode, with a ``failure`` (the diagnosis) if failed."""
    from harness.imageio import atomic_path
    from harness.jsonio import dumps

    failures = sum(not c.passed for c in cases)
    suite = ET.Element("testsuite", name="harness validate", tests=str(len(cases)), failures=str(failures),
                       errors="0", time=f"{sum(c.seconds for c in cases):.3f}")
    ET.SubElement(ET.SubElement(suite, "properties"), "property", name="command", value=command)
    for case in cases:
        element = ET.SubElement(suite, "testcase", classname=f"validate.{case.scene}", name=case.shading,
                                time=f"{case.seconds:.3f}")
        details = dumps(case.to_json(), indent=1)
        if not case.passed:
            failure = ET.SubElement(element, "failure", message=case.diagnosis, type="ValidationFailure")
            failure.text = "\n".join(filter(None, [*(case.verdict.failures if case.verdict else []),
                                                   case.stderr_tail, *case.files.values()]))
        ET.SubElement(element, "system-out").text = details
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as temporary:
        ET.ElementTree(suite).write(temporary, encoding="utf-8", xml_declaration=True)


# -- CLI -----------------------------------------------------------------------------------------------------

def cmd_validate(args) -> int:
    from harness.cli import EXIT_FAILED, EXIT_OK, parse_thresholds, print_json, table
    from harness.export import parse_size
    from harness.scene.catalog import canonical_scene_paths

    thresholds = parse_thresholds(args.fail_above) if args.fail_above else None
    size = parse_size(args.size) if args.size else None
    scenes = args.scenes or [str(p) for p in canonical_scene_paths()]
    # Every output before the first case runs: a JUnit file that cannot be written is found now, not after
    # every renderer has run.
    check_output_dir(args.out)
    check_output_dir(args.cache or cache_dir_default(), "--cache")
    if args.junit:
        check_output_file(args.junit, "--junit")

    def progress(case: Case) -> None:
        if not args.json:
            print(f"{case.scene} {case.shading}: {'PASS' if case.passed else 'FAIL'} ({case.seconds:.2f} s)"
                  + ("" if case.passed else f" {case.diagnosis}"), file=sys.stderr)

    cases = validate(args.cmd, scenes, shadings=args.shading or SHADINGS, out_dir=args.out,
                     thresholds=thresholds, against=args.against, timeout=args.timeout, refs_dir=args.refs,
                     cache_dir=args.cache, size=size, output_format=args.output_format, progress=progress)
    if args.junit:
        write_junit(args.junit, cases, args.cmd)
    failed = [c for c in cases if not c.passed]
    if args.json:
        print_json({"passed": not failed, "cases": [c.to_json() for c in cases]})
    else:
        columns, rows = table_rows(cases, args.against)
        table(f"harness validate: {len(cases) - len(failed)} of {len(cases)} passed "
              f"(thresholds against the {args.against} reference)", columns, rows)
        for case in failed:
            where = f"; maps in {case.case_dir}" if case.files else ""
            print(f"FAIL {case.scene} {case.shading}: {case.diagnosis}{where}", file=sys.stderr)
            if case.stderr_tail:
                print("  " + case.stderr_tail.replace("\n", "\n  "), file=sys.stderr)
        print(f"results: {Path(args.out) / 'validate.json'}")
    return EXIT_FAILED if failed else EXIT_OK


def add_commands(subparsers, parser_class) -> None:
    """Register ``harness validate``."""
    from harness.cli import float_option

    v = subparsers.add_parser("validate", help="run an external renderer on every scene and shading mode and "
                                               "judge its images against the references")
    v.add_argument("--cmd", required=True,
                   help="renderer command with placeholders {scene} (scene.json), {scene_dir}, {out} (image "
                        "to write), {shading}, {width}, {height}, {name}, {python}")
    v.add_argument("--scenes", nargs="+", metavar="SCENE",
                   help="scene files or names of bundled scenes (default: the canonical scenes)")
    v.add_argument("--shading", action="append", choices=SHADINGS, help="repeatable; default all three")
    v.add_argument("--fail-above", action="append", default=[], metavar="METRIC[@MASK]=VALUE",
                   help="thresholds on the --against reference (default: rmse on interior and highlight "
                        f"<= {BASELINE_FACTOR:g}× the harness rasterizer's + display rounding)")
    v.add_argument("--against", choices=GEOMETRIES, default="mesh",
                   help="reference the thresholds apply to: the same mesh (default) or the analytic truth")
    v.add_argument("--timeout", type=float_option("--timeout", 0.0, lo_open=True), default=DEFAULT_TIMEOUT,
                   metavar="S", help="seconds per run")
    v.add_argument("--junit", metavar="FILE", help="write JUnit XML here")
    v.add_argument("--out", default="harness-validate", metavar="DIR",
                   help="exported scenes, outputs, logs, failure maps, validate.json")
    v.add_argument("--refs", metavar="DIR", help="reference set to use (harness refs build --geometry both)")
    v.add_argument("--cache", metavar="DIR",
                   help=f"reference cache (default ${CACHE_ENV} or {DEFAULT_CACHE})")
    v.add_argument("--size", metavar="WxH", help="override every scene's resolution")
    v.add_argument("--output-format", choices=OUTPUT_FORMATS, default="exr", help="the extension of {out}")
    v.add_argument("--json", action="store_true")
    v.set_defaults(func=cmd_validate)
