"""Measure every config of a preset on each scene: time (median of repeats after a warm-up render) and error
against the ground truth, appended to a JSONL file as each config finishes so that a rerun resumes.

Ground truth: Mitsuba's render of the exact analytic surfaces in direct mode, one sample at each pixel
centre, at the config's resolution. Objects without an analytic form (the teapot) are rendered as their
finest mesh, tessellation :data:`REFERENCE_TESSELLATION`. Path configs are compared with path mode at
``path_reference_spp`` instead: the physically based image (normalized BSDFs, no ambient term) is not the
local model's, so only its own converged render tells how far N samples are from convergence.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import time
import uuid
from collections.abc import Callable, Sequence
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from harness.metrics import compare, standard_masks
from harness.scene import load_scene
from harness.scene import model as m
from harness.scene.energy import energy_conserving
from harness.sweep import MASKS, METRICS
from harness.sweep.config import BASELINE, Config, Preset, preset

#: Tessellation of the mesh that stands in for the truth where an object has no analytic form.
REFERENCE_TESSELLATION = 32
#: Seed of the path reference; the configs use seed 0, so their samples are not the reference's first ones.
PATH_REFERENCE_SEED = 1
RESULTS_FILE = "results.jsonl"

NOTE_SSAA = ("SSAA configs are compared with a reference sampled at pixel centres: SSAA trades edge "
             "aliasing against that reference, so their silhouette_band error is not aliasing removed but "
             "a different filter; read interior for shading error.")
NOTE_SCALE = ("Configs at another resolution are compared with a reference at their own resolution: they "
              "render another image, so the Pareto front, the summary and the budget answers leave them out "
              "(they are in the table and the plot).")
NOTE_PATH = ("Path configs (Mitsuba path mode, normalized BSDFs, no ambient) are compared with path mode at "
             "{spp} spp, their own converged reference, not with the local model's truth; that reference's "
             "own noise adds about spp/{spp} to the squared error of an spp-sample config.")
NOTE_TIME = ("Times: median and minimum of {repeats} renders after a warm-up render, in one process, on "
             "{threads}, by wall clock and by the CPU time of the rendering thread; compile_s is the "
             "warm-up's extra wall time (JIT, caches), run_compile_s harness.raster.compile(). Raster: the "
             "whole render() call; path: mi.render and the image copy, the scene loaded beforehand.")

Progress = Callable[[str, dict], None]


def scene_tessellation(scene: m.Scene) -> int | None:
    """The tessellation every tessellated object shares, None if they differ (or none has one)."""
    values = {obj.tessellation for obj in scene.objects if hasattr(obj, "tessellation")}
    return values.pop() if len(values) == 1 else None


def reference_scene(scene: m.Scene) -> tuple[m.Scene, list[str]]:
    """``scene`` with each object lacking an analytic form at :data:`REFERENCE_TESSELLATION`, and notes."""
    objects, notes = [], []
    for obj in scene.objects:
        if not obj.analytic and hasattr(obj, "tessellation"):
            notes.append(f"{obj.name or obj.shape} has no analytic form: the ground truth is Mitsuba's "
                         f"render of its mesh at tessellation {REFERENCE_TESSELLATION} (geometry='mesh'), so "
                         f"a raster config at that tessellation measures rasterization error only.")
            obj = dataclasses.replace(obj, tessellation=REFERENCE_TESSELLATION)
        elif not obj.analytic:
            notes.append(f"{obj.name or obj.shape} is a mesh file: the ground truth is Mitsuba's render of "
                         f"that mesh.")
        objects.append(obj)
    return dataclasses.replace(scene, objects=tuple(objects)), notes


def with_scale(scene: m.Scene, scale: float) -> m.Scene:
    """``scene`` rendered at ``scale`` times its resolution (whole pixels, at least 1)."""
    if scale == 1:
        return scene
    camera = scene.camera
    width, height = max(1, round(camera.width * scale)), max(1, round(camera.height * scale))
    return dataclasses.replace(scene, camera=dataclasses.replace(camera, width=width, height=height))


def applicable(scene: m.Scene, configs: Sequence[Config]) -> tuple[list[Config], list[str]]:
    """The configs that make sense for ``scene``, and notes on what was left out and why."""
    _, notes = reference_scene(scene)
    if not notes:
        return list(configs), []
    kept = [c for c in configs if c.tessellation is None or c.tessellation <= REFERENCE_TESSELLATION]
    dropped = len(configs) - len(kept)
    if dropped:
        return kept, [f"{dropped} configs with tessellation > {REFERENCE_TESSELLATION} left out: finer than "
                      f"the reference mesh."]
    return kept, []


def reference_name(config: Config, path_reference_spp: int) -> str:
    """What ``config`` is compared with: part of the resume key, as path references differ by preset."""
    return "truth" if config.backend == "raster" else f"path at {path_reference_spp} spp"


class References:
    """One scene's references, rendered on first use and kept: truth and masks per scale, path per scale."""

    def __init__(self, scene: m.Scene, path_reference_spp: int):
        self.truth_scene, self.notes = reference_scene(scene)
        #: What the raster configs are compared with, in a few words.
        self.description = (f"mesh truth (tessellation {REFERENCE_TESSELLATION})" if self.notes
                            else "analytic truth")
        self.path_scene, scales = energy_conserving(self.truth_scene)
        self.path_notes = [f"path mode: {s.describe()}, in the configs and their reference alike." for s in scales]
        self.path_reference_spp = path_reference_spp
        self._truth: dict[float, tuple] = {}
        self._path: dict[float, object] = {}

    def truth(self, scale: float):
        """(rgb, masks) of the direct-mode truth at ``scale``: the masks of :data:`harness.sweep.MASKS`."""
        if scale not in self._truth:
            from harness.mitsuba.render import render_scene

            result = render_scene(with_scale(self.truth_scene, scale), geometry="analytic", mode="direct")
            masks = standard_masks(result.aovs)
            self._truth[scale] = (result.rgb, {k: masks[k] for k in MASKS if k in masks})
        return self._truth[scale]

    def path(self, scale: float):
        if scale not in self._path:
            from harness.mitsuba.render import render_scene

            self._path[scale] = render_scene(with_scale(self.path_scene, scale), mode="path",
                                             spp=self.path_reference_spp, seed=PATH_REFERENCE_SEED).rgb
        return self._path[scale]


#: The timer of each of :data:`harness.sweep.CLOCKS`: CPU time of the calling thread, which on one thread
#: (:func:`thread_count`) is the wall time less what other processes took of the core, and wall time.
TIMERS = {"cpu": time.thread_time, "wall": time.perf_counter}


def _time_renders(render: Callable[[], object], repeats: int) -> dict:
    """One warm-up render, then ``repeats`` timed ones, by every clock; ``render`` returns the image."""
    def timed():
        start = {name: timer() for name, timer in TIMERS.items()}
        image = render()
        return image, {name: timer() - start[name] for name, timer in TIMERS.items()}

    image, first = timed()
    runs = [timed()[1] for _ in range(repeats)]
    out = {"image": image}
    for name in TIMERS:
        seconds = [r[name] for r in runs]
        out[name] = {"median_s": statistics.median(seconds), "min_s": min(seconds), "first_s": first[name]}
    out["compile_s"] = max(0.0, first["wall"] - out["wall"]["median_s"])
    return out


def measure_config(scene: m.Scene, config: Config, references: References, repeats: int) -> dict:
    """Time ``config`` on ``scene`` and measure its error; the record without scene or run fields.

    Raster: the whole :func:`harness.raster.render` call of the colour only (``aovs=()``: a timed frame
    computes no AOV nobody reads; it caches triangulation and shadow BVH across calls). Path: ``mi.render``
    and the copy of its image, the Mitsuba scene loaded once beforehand.
    """
    truth, masks = references.truth(config.scale)
    if config.backend == "raster":
        from harness.raster import render

        scaled = with_scale(scene, config.scale)

        def once():
            return render(scaled, shading=config.shading, interp=config.interp, ssaa=config.ssaa,
                          dtype=config.dtype, tessellation=config.tessellation, aovs=()).rgb

        family = "truth"
        triangles = sum(len(obj.triangulate(config.tessellation).faces) for obj in scaled.objects)
    else:
        from harness.mitsuba.render import interruptible, load

        # The masks stay the truth's (path mode has no term AOVs). The references are rendered before the
        # config's variant is selected: they may select another one.
        truth = references.path(config.scale)
        scaled = with_scale(references.path_scene, config.scale)
        mi_scene, _ = load(scaled, mode="path", spp=config.spp, variant=config.variant)
        import drjit as dr
        import mitsuba as mi

        def once():  # one mi.render call, as timed (not render_array's calls of bounded size)
            with interruptible():
                image = np.array(mi.render(mi_scene, spp=config.spp, seed=0), copy=True)
                dr.sync_thread()
            return image[..., :3]  # the film's R, G, B come first, then the integrator's AOVs

        family, triangles = "path", None
    measured = _time_renders(once, repeats)
    image = measured.pop("image")
    errors = compare(truth, image, metrics=list(METRICS), masks=masks)
    return {"key": config.key, "reference": reference_name(config, references.path_reference_spp),
            "label": config.label(scene_tessellation(scene)), "family": family,
            "config": config.to_dict(), "width": scaled.camera.width, "height": scaled.camera.height,
            "triangles": triangles, "repeats": repeats, **measured, "errors": errors}


def read_results(path: Path) -> list[dict]:
    """Every complete record of a results file, in order; a torn last line (a killed run) is skipped."""
    if not path.exists():
        return []
    records = []
    for line in path.read_text().splitlines():
        try:
            records.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return records


def _append(path: Path, record: dict) -> None:
    from harness.jsonio import dumps

    text = dumps(record, indent=None, sort_keys=False) + "\n"
    with path.open("a") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def load_scenes(paths: Sequence[str | Path]) -> list[m.Scene]:
    """Load every scene before anything is rendered; names must differ (they name the output folders)."""
    scenes = [load_scene(p) for p in paths]
    names = [s.name for s in scenes]
    duplicate = next((n for n in names if names.count(n) > 1), None)
    if duplicate:
        raise ValueError(f"scenes: two scenes are named {duplicate!r}; give them different file names")
    return scenes


@contextmanager
def thread_count(threads: int | None):
    """Run the rasterizer and Mitsuba (Dr.Jit) on ``threads`` threads inside the block; None: as is.

    On a machine other processes share, a parallel kernel waits for its slowest thread: here two rasterizer
    threads gave medians of 5 ms with 60 ms stalls where one thread gave a steady 1.9 ms.
    """
    if threads is None:
        yield
        return
    if isinstance(threads, bool) or not isinstance(threads, int) or threads < 1:
        raise ValueError(f"threads: must be an integer >= 1 or None (all cores), got {threads!r}")
    from harness import threads as stage_threads
    from harness.mitsuba.variant import configure_llvm

    configure_llvm()
    import drjit as dr

    before = dr.thread_count()
    dr.set_thread_count(threads)
    try:
        with stage_threads.limited(threads):
            yield
    finally:
        dr.set_thread_count(before)


def run_sweep(scene_paths: Sequence[str | Path], out: str | Path, *, preset_name: str = "quick",
              configs: Sequence[Config] | None = None, repeats: int | None = None, threads: int | None = 1,
              progress: Progress | None = None) -> dict:
    """Measure each scene's configs not yet in ``out/results.jsonl`` and return every record of the plan.

    Parameters
    ----------
    scene_paths
        Scene files.
    out
        Output folder; ``results.jsonl`` in it is appended to, one record per measured config.
    preset_name : {"quick", "full"}
        Which :func:`harness.sweep.config.preset` to run.
    configs, repeats
        Override the preset's configs (the baseline is always added first) and timed renders per config.
    threads
        Threads of the rasterizer and of Mitsuba while timing (see :func:`thread_count`); None: all cores.
    progress
        Called as ``progress("plan", {"total": n})`` once, then ``progress("config", {...})`` per config,
        with ``scene``, ``label`` and ``skipped`` (already measured).

    Returns
    -------
    dict
        ``preset``, ``repeats``, ``path_reference_spp``, ``threads``, ``runs`` (run id ->
        ``raster_compile_s``), and ``scenes``: per scene ``name``, ``file``, ``hash``, ``tessellation``,
        ``reference`` (what the raster configs are compared with), ``notes``, ``records`` (the latest
        record of each planned config) and ``baselines`` (run id -> clock -> the baseline's median time in
        that run). A record holds ``wall`` and ``cpu`` (each
        ``median_s``, ``min_s``, ``first_s``: of the timed renders, and of the warm-up) and ``compile_s``.

    Notes
    -----
    A config is skipped when a record with the same scene hash, config key, reference and thread count
    exists. The baseline (:data:`harness.sweep.config.BASELINE`) is measured again in every run that
    measures anything, so that each record's time ratio is against a baseline timed in the same process.
    """
    chosen = preset(preset_name)
    if configs is not None:
        chosen = Preset(chosen.name, tuple(dict.fromkeys([BASELINE, *configs])), chosen.repeats,
                        chosen.path_reference_spp)
    if repeats is not None:
        if isinstance(repeats, bool) or not isinstance(repeats, int) or repeats < 1:
            raise ValueError(f"repeats: must be an integer >= 1, got {repeats!r}")
        chosen = dataclasses.replace(chosen, repeats=repeats)
    scenes = load_scenes(scene_paths)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with thread_count(threads):
        model = _measure(scenes, out / RESULTS_FILE, chosen, threads, progress)
    return {"preset": chosen.name, "repeats": chosen.repeats, "path_reference_spp": chosen.path_reference_spp,
            "threads": threads, **model}


def _measure(scenes: Sequence[m.Scene], results_path: Path, chosen: Preset, threads: int | None,
             progress: Progress | None) -> dict:
    existing = read_results(results_path)
    done = {(r["scene_hash"], r["key"], r["reference"], r["threads"]) for r in existing}

    def identity(config: Config) -> tuple[str, str, int | None]:
        return config.key, reference_name(config, chosen.path_reference_spp), threads

    plans = []
    for scene in scenes:
        scene_hash = scene.content_hash()
        kept, plan_notes = applicable(scene, chosen.configs)
        todo = {c for c in kept if (scene_hash, *identity(c)) not in done}
        if todo:
            todo.add(BASELINE)  # kept[0]: each run times its own baseline first
        plans.append((scene, scene_hash, kept, plan_notes, todo))
    if progress:
        progress("plan", {"total": sum(len(kept) for _, _, kept, _, _ in plans)})
    run_id = f"{time.strftime('%Y%m%dT%H%M%S')}-{uuid.uuid4().hex[:8]}"
    compile_s = None
    if any(c.backend == "raster" for *_, todo in plans for c in todo):
        from harness.raster import compile as compile_raster

        compile_s = compile_raster()
    records = list(existing)
    model_scenes = []
    for scene, scene_hash, kept, plan_notes, todo in plans:
        references = References(scene, chosen.path_reference_spp)
        tessellation = scene_tessellation(scene)
        for config in kept:
            if config in todo:
                measured = measure_config(scene, config, references, chosen.repeats)
                record = {"scene": scene.name, "scene_hash": scene_hash, "run_id": run_id, "threads": threads,
                          "run_compile_s": compile_s, **measured}
                _append(results_path, record)
                records.append(record)
            if progress:
                progress("config", {"scene": scene.name, "label": config.label(tessellation),
                                    "skipped": config not in todo})
        mine = [r for r in records if r["scene_hash"] == scene_hash]
        latest = {(r["key"], r["reference"], r["threads"]): r for r in mine}
        on = "all cores" if threads is None else f"{threads} thread(s)"
        notes = [*references.notes, *plan_notes, NOTE_TIME.format(repeats=chosen.repeats, threads=on),
                 NOTE_SSAA]
        if any(c.scale != 1 for c in kept):
            notes.append(NOTE_SCALE)
        if any(c.backend == "path" for c in kept):
            notes += [NOTE_PATH.format(spp=chosen.path_reference_spp), *references.path_notes]
        model_scenes.append({
            "name": scene.name, "file": str(scene.file), "hash": scene_hash, "tessellation": tessellation,
            "reference": references.description,
            "notes": notes, "records": [latest[identity(c)] for c in kept if identity(c) in latest],
            "baselines": {r["run_id"]: {c: r[c]["median_s"] for c in TIMERS} for r in mine
                          if r["key"] == BASELINE.key}})
    hashes = {scene_hash for _, scene_hash, *_ in plans}
    runs = {r["run_id"]: {"raster_compile_s": r.get("run_compile_s")}
            for r in records if r["scene_hash"] in hashes}
    return {"runs": runs, "scenes": model_scenes}
