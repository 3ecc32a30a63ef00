"""Running someone else's renderer through the command protocol, case by case, and judging what it wrote."""

from __future__ import annotations

import contextlib
import os
import re
import shlex
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.errors import ParameterError, UserError
from harness.interrupts import deferred
from harness.paths import safe_name
from harness.validate.display import Display, given_display
from harness.validate.judge import Verdict, clamped, judge
from harness.validate.methods import PipelineRenders
from harness.validate.references import Reference, load_reference
from harness.vocabulary import GEOMETRIES, SHADINGS, VALIDATE_TIMEOUT
from harness.vocabulary import IMAGE_FORMATS as OUTPUT_FORMATS

PLACEHOLDERS = ("scene", "scene_dir", "out", "shading", "width", "height", "name", "python")


#: Lines of the renderer's stderr shown for a crash.
STDERR_TAIL = 8


DEFAULT_TIMEOUT = VALIDATE_TIMEOUT
#: Seconds an interrupted renderer has after SIGTERM to exit before its process group is killed: time to remove
#: its temporaries, short enough that Ctrl-C is not kept waiting.
STOP_GRACE_S = 1.0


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
        raise ParameterError("command", f"cannot split {template!r}: {exc}") from None
    if not argv:
        raise ParameterError("command", "empty command")
    used = set()
    for arg in argv:
        for name in re.findall(r"\{([^{}]*)\}", arg.replace("{{", "").replace("}}", "")):
            if name not in PLACEHOLDERS:
                raise ParameterError("command", f"unknown placeholder {{{name}}}; known: "
                                f"{', '.join('{' + p + '}' for p in PLACEHOLDERS)}")
            used.add(name)
    if "out" not in used:
        raise ParameterError("command", "needs {out}, the image file the renderer must write")
    if len(shadings) > 1 and "shading" not in used:
        raise ParameterError("command", f"has no {{shading}}, so it would render the same image for "
                        f"{', '.join(shadings)}; add {{shading}} or choose one mode with --shading")
    return argv


def run_command(argv: Sequence[str], values: dict[str, str], case_dir: Path, timeout: float) -> Run:
    """Run the renderer with the placeholders filled in; its stdout and stderr go to files in ``case_dir``.

    The renderer runs in a session of its own (a Ctrl-C at the terminal reaches only us); on an interrupt
    (``KeyboardInterrupt``) its whole process group is stopped (:func:`_stop_group`) before the interrupt goes on.
    """
    filled = [arg.format_map(values) for arg in argv]
    stdout, stderr = case_dir / "stdout.txt", case_dir / "stderr.txt"
    start = time.perf_counter()
    process = None
    with open(stdout, "wb") as out, open(stderr, "wb") as err:
        try:
            with deferred():  # an interrupt inside Popen would leave a renderer started that no one stops
                process = subprocess.Popen(filled, stdin=subprocess.DEVNULL, stdout=out, stderr=err,
                                           start_new_session=True)
            returncode = process.wait(timeout=timeout)
            timed_out = False
        except OSError as exc:
            problem = f"could not start {filled[0]!r}: {exc.strerror}"
            return Run(filled, None, 0.0, stdout, stderr, start_error=problem)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)  # the whole group: a wrapper's children too
            process.wait()
            returncode, timed_out = None, True
        except KeyboardInterrupt:
            if process is not None:
                _stop_group(process)
            raise
    return Run(filled, returncode, time.perf_counter() - start, stdout, stderr, timed_out=timed_out)


def _stop_group(process: subprocess.Popen) -> None:
    """Stop the renderer's process group: SIGTERM, then SIGKILL to what is left after :data:`STOP_GRACE_S` (at
    once at a second interrupt); returns once the renderer itself has exited."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGTERM)
    with contextlib.suppress(subprocess.TimeoutExpired, KeyboardInterrupt):
        process.wait(timeout=STOP_GRACE_S)
    # Also when the renderer has exited: children of a wrapper that ignore SIGTERM are still in its group (the
    # group's id is not reused while it has members; once it has none, this finds nothing).
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)
    process.wait()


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

    found = next((p for p in _accepted_outputs(path) if p.is_file()), None)
    if found is None:
        return None, None, f"wrote no image at {path}"
    try:
        image, _ = read_image(found)
    except UserError as exc:
        return None, found, f"unreadable image: {exc}"
    return image, found, None


def _accepted_outputs(path: Path) -> list[Path]:
    """``path``, then the same name in the other accepted formats."""
    return [path] + [path.with_suffix(f".{ext}") for ext in OUTPUT_FORMATS if f".{ext}" != path.suffix]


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
    #: The spec of the case's viewer on the run's page (:func:`harness.validate.page.write_case_viewer`); None
    #: without an image of the reference's size to show.
    viewer: dict | None = None

    def to_json(self, relative_to: str | Path | None = None) -> dict:
        """The case as JSON; with ``relative_to``, its paths (``case_dir``, ``output``, ``files``,
        ``references``) relative to that folder (as ``validate.json`` writes them), else as they were made."""
        def path(p) -> str:
            return os.path.relpath(Path(p).resolve(), Path(relative_to).resolve()) if relative_to else str(p)

        out = {"scene": self.scene, "shading": self.shading, "passed": self.passed,
               "diagnosis": self.diagnosis, "seconds": round(self.seconds, 4), "case_dir": path(self.case_dir),
               "output": path(self.output) if self.output else None, "stderr_tail": self.stderr_tail,
               "files": {k: path(v) for k, v in self.files.items()},
               "references": {k: path(v) for k, v in self.references.items()}, "argv": self.argv}
        if self.verdict is not None:
            v = self.verdict
            out.update(display=v.display, method=v.method.to_json() if v.method else None,
                       identified=v.identified, conventions=v.method.conventions if v.method else {},
                       shadows=[f.to_json() for f in v.shadows])
            out.update(problem=v.problem, location=v.location, failures=v.failures, skipped=v.skipped,
                       checks=[{"check": c.key, "value": c.value, "ours": c.ours, "limit": c.limit}
                               for c in v.checks],
                       other={k: {"value": a, "ours": b} for k, (a, b) in v.other.items()},
                       reports=v.reports)
        return out


def write_failure_maps(case_dir: Path, image: np.ndarray, reference: Reference, ours: np.ndarray,
                       display: Display | None = None, clamp: str = "none") -> dict:
    """Reference, test and ours as EXR + PNG, and the error maps of test against the reference as judged.

    With a ``display`` (the verdict's :attr:`~harness.validate.judge.Verdict.transform`) the maps
    ``test_vs_<geometry>_*`` are of the difference the verdict measured, against the reference as that display
    shows it (written beside, ``reference_<geometry>_displayed``), and ``test_vs_<geometry>_raw_*`` of the
    difference from the scene-referred reference (which a clip alone makes large in the highlight). A ``clamp``
    of the terms (the verdict's) is applied to the reference before the display.
    """
    from harness.imageio import write_exr_image, write_png_preview
    from harness.metrics import write_error_maps

    stem = f"test_vs_{reference.geometry}"
    shown = clamped(reference, clamp).rgb if clamp != "none" else reference.rgb
    judged = shown if display is None else display.apply(shown)
    images = [(f"reference_{reference.geometry}", reference.rgb), ("test", image), ("ours", ours)]
    if display is not None or clamp != "none":
        images.append((f"reference_{reference.geometry}_displayed", judged))
    files = {}
    for name, rgb in images:
        write_exr_image(case_dir / f"{name}.exr", rgb.astype(np.float32))
        write_png_preview(case_dir / f"{name}.png", rgb)
        files[name] = str(case_dir / f"{name}.png")
    maps = write_error_maps(case_dir, stem, judged, image)
    files.update({f"error_{kind}": str(paths["png"]) for kind, paths in maps.items()})
    if display is not None or clamp != "none":
        raw = write_error_maps(case_dir, f"{stem}_raw", reference.rgb, image)
        files.update({f"error_{kind}_raw": str(paths["png"]) for kind, paths in raw.items()})
    return files


def validate(command: str, scenes: Sequence, *, shadings: Sequence[str] = SHADINGS, out_dir: str | Path,
             thresholds: Sequence[tuple[str, str, float]] | None = None, against: str = "mesh",
             timeout: float = DEFAULT_TIMEOUT, refs_dir: str | Path | None = None,
             cache_dir: str | Path | None = None, size: tuple[int, int] | None = None,
             output_format: str = "exr", output_range: tuple[float, float] | None = None,
             bits: int | None = None, require_method: bool = True, progress=None) -> list[Case]:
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
        reference, test and error maps (``cases/NAME-SHADING/``), ``validate.json`` (its paths relative to
        ``out_dir``) and the run's page, ``index.html`` with its viewers' data in ``viewer-data/``
        (:mod:`harness.validate.page`).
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
    output_range, bits
        The renderer writes display-referred values: clipped to ``output_range`` (low, high) and/or quantised to
        ``bits`` linear bits; the references are transformed alike. Default: detected per image
        (:mod:`harness.validate.display`).
    require_method
        Fail a case whose image matches another shading method than asked (:mod:`harness.validate.methods`);
        False reports it only.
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
    from harness.validate.page import viewer_key, write_page

    shadings = list(dict.fromkeys(shadings))  # a mode asked twice is one case
    argv = check_command(command, shadings)
    unknown = [s for s in shadings if s not in SHADINGS]
    if unknown or not shadings:
        raise ParameterError("shadings", f"choose from {', '.join(SHADINGS)}, got {', '.join(unknown) or 'none'}")
    if against not in GEOMETRIES:
        raise ParameterError("against", f"choose from {', '.join(GEOMETRIES)}, got {against!r}")
    if output_format not in OUTPUT_FORMATS:
        raise ParameterError("output_format", f"choose from {', '.join(OUTPUT_FORMATS)}, got {output_format!r}")
    if not timeout > 0:
        raise ParameterError("timeout", f"must be a positive number of seconds, got {timeout}")
    display = given_display(output_range, bits)
    loaded = [with_size(resolve_scene(s), size) for s in scenes]
    names = [scene.name for scene in loaded]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate:
        raise ParameterError("scenes", f"two scenes are named {duplicate!r}; their outputs would collide")
    out = Path(out_dir)
    # Every reference before the first run: a reference set that lacks one is a usage error, found up front.
    references = [{g: load_reference(scene, g, cache_dir=cache_dir, refs_dir=refs_dir) for g in GEOMETRIES}
                  for scene in loaded]
    cases: list[Case] = []
    keys: set[str] = set()
    for scene, refs in zip(loaded, references, strict=True):
        scene_json = export_scene(scene, out / "scenes" / safe_name(scene.name))
        candidate_renders = PipelineRenders(scene)  # our image of each pipeline, for every shading mode of the scene
        for shading in shadings:
            ours = render(scene, shading=shading).rgb.astype(np.float64)
            key = viewer_key(scene.name, shading, keys)
            case = _run_case(argv, scene, scene_json, shading, out, refs, against, ours, thresholds, timeout,
                             output_format, display, require_method, candidate_renders, key)
            cases.append(case)
            if progress:
                progress(case)
    from harness.jsonio import write_json

    # Paths relative to out_dir, so that the folder can be moved or archived as a whole.
    write_json(out / "validate.json", {"command": command, "cases": [c.to_json(out) for c in cases]})
    write_page(out, cases, command, against)
    return cases


def _run_case(argv, scene, scene_json: Path, shading: str, out: Path, refs: dict[str, Reference],
              against: str, ours: np.ndarray, thresholds, timeout: float, output_format: str,
              display: Display | None = None, require_method: bool = True,
              candidate_renders: PipelineRenders | None = None, viewer_key: str = "case") -> Case:
    case_dir = out / "cases" / f"{safe_name(scene.name)}-{shading}"
    case_dir.mkdir(parents=True, exist_ok=True)
    target = case_dir / f"render.{output_format}"
    for stale in case_dir.iterdir():  # an image left by an earlier run must not pass for this one's
        if stale.is_file():
            stale.unlink()
    values = {"scene": str(scene_json), "scene_dir": str(scene_json.parent), "out": str(target),
              "shading": shading, "width": str(scene.camera.width), "height": str(scene.camera.height),
              "name": scene.name, "python": sys.executable}
    try:
        run = run_command(argv, values, case_dir, timeout)
    except KeyboardInterrupt:  # the renderer was stopped mid-run: an image it had begun is no image to read later
        for partial in _accepted_outputs(target):
            partial.unlink(missing_ok=True)
        raise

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
    png = found.suffix.lower() == ".png"
    verdict = judge(image, refs[against], ours, other=refs[other], thresholds=thresholds, ldr=png,
                    display=None if png else display, scene=scene, shading=shading, require_method=require_method,
                    candidate_renders=candidate_renders)
    case = Case(scene.name, shading, verdict.passed, verdict.diagnosis, run.seconds, case_dir, run.argv,
                output=found, verdict=verdict, references={g: str(r.path) for g, r in refs.items()})
    if not verdict.passed and verdict.reports:
        case.files = write_failure_maps(case_dir, image, refs[against], ours, verdict.transform, verdict.clamp)
    if image.shape == refs[against].rgb.shape:
        from harness.validate.page import write_case_viewer

        case.viewer = write_case_viewer(out, viewer_key, image, refs[against], verdict, ours, candidate_renders)
    return case
