"""Reference sets: a folder of EXR references (+ AOVs, + PNG previews) and a ``manifest.json``.

Layout of ``reference/NAME/``::

    manifest.json          one entry per item: scene hash, parameters, versions, variant, spp,
                           render time, SHA-256 of every file of the item, the render plan it was
                           rendered with (``plan``), each backend's minimal plan (``minimal_plans``)
                           and the factor each material's kd and ks were divided by in path mode
                           (``energy``, :mod:`harness.scene.energy`; ``{}`` when none was)
    <item>.exr             RGB + AOV channels (linear float32)
    <item>.png             sRGB preview
    .items/<item>.json     per-item record, written atomically when the item is complete

An item is one scene in one configuration (geometry, mode, spp). Every file is written to a temporary
name and renamed, and an item's record is written last, so an interrupted build loses at most the items
in flight: ``build`` skips every item whose record, files and scene hash are intact, and merges the
records into the manifest once at the end. ``verify`` detects missing, changed and corrupt files and
scenes edited since their items were rendered.

Items are rendered one after the other in this process, in a pool of spawned processes, or on a
dask.distributed cluster (:mod:`harness.executors`); each worker writes its item's files and record, and
only this process writes the manifest. A worker that dies costs only the items in flight, which are
rendered again.

Fault injection (tests only): with ``HARNESS_TEST_KILL_ONCE=KEY`` in its environment, the process rendering
item ``KEY`` kills itself with ``SIGKILL`` after writing the item's images and before its record, the
first time only (the file ``.items/KEY.killed`` records that it happened).
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import signal
import tempfile
import time
from collections.abc import Callable, Iterable
from dataclasses import asdict, dataclass
from pathlib import Path

from harness.errors import UserError
from harness.executors import ATTEMPTS
from harness.paths import safe_name

MANIFEST = "manifest.json"
ITEMS_DIR = ".items"
FORMAT_VERSION = 1
#: Environment variable of the fault-injection hook (see the module docstring).
KILL_ONCE_ENV = "HARNESS_TEST_KILL_ONCE"


@dataclass(frozen=True)
class Item:
    """One reference image to build: a scene file in one configuration."""

    scene: str  # path of the scene file
    geometry: str = "analytic"
    mode: str = "phong"
    spp: int = 1

    @property
    def key(self) -> str:
        """The item's file names: the scene file's stem, ``@mesh`` and ``@pathN`` when not the defaults."""
        stem = safe_name(Path(self.scene).stem)
        suffix = "" if self.geometry == "analytic" else f"@{self.geometry}"
        if self.mode != "phong":
            suffix += f"@{self.mode}{self.spp}"
        return stem + suffix


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_json_atomic(path: Path, data) -> None:
    from harness.imageio import atomic_path

    with atomic_path(path) as tmp:
        tmp.write_text(json.dumps(data, indent=2, sort_keys=True) + "\n")


def environment() -> dict:
    import drjit
    import mitsuba

    from harness import __version__
    from harness.mitsuba.variant import configure_llvm

    llvm = configure_llvm()
    return {"harness": __version__, "mitsuba": mitsuba.__version__, "drjit": drjit.__version__,
            "python": platform.python_version(), "machine": platform.machine(),
            "llvm": llvm.path, "llvm_source": llvm.source}


def render_item(item: Item, out_dir: str, variant: str = "auto", *, base_dir: str | None = None,
                threads: int | None = None) -> dict:
    """Render one item into ``out_dir`` and return its record (also written to ``.items/KEY.json``).

    Parameters
    ----------
    item
        What to render.
    out_dir
        The reference set's folder.
    variant
        Mitsuba variant (``"auto"``: the best available).
    base_dir
        Folder that a relative ``item.scene`` is relative to (the driver's working directory, for workers
        that run elsewhere); ``None``: this process's working directory.
    threads
        Dr.Jit threads for this process (so that the workers of a local pool share the cores instead of each
        spreading over all of them); ``None``: Dr.Jit's default.
    """
    from harness.imageio import write_exr_image, write_png_preview
    from harness.mitsuba.render import render_scene
    from harness.plan import derive_plan
    from harness.scene import load_scene
    from harness.scene.energy import energy_conserving

    out = Path(out_dir)
    scene = load_scene(Path(base_dir or ".", item.scene))
    if threads:
        import drjit as dr

        dr.set_thread_count(threads)
    scales = []
    if item.mode == "path":  # path mode's normalized BSDF needs kd + ks <= 1: scaled as the record says
        rendered, scales = energy_conserving(scene)
    else:
        rendered = scene
    result = render_scene(rendered, geometry=item.geometry, mode=item.mode, spp=item.spp, variant=variant)
    scene_hash = scene.content_hash()
    # What a minimal render of this scene would model, per backend (Mitsuba's only for the local model).
    minimal_plans = {"raster": derive_plan(scene, "raster").to_dict()}
    if item.mode == "phong":
        minimal_plans["mitsuba"] = derive_plan(scene, "mitsuba", geometry=item.geometry).to_dict()
    exr, png = out / f"{item.key}.exr", out / f"{item.key}.png"
    write_exr_image(exr, result.rgb, result.aovs,
                    metadata={"scene_hash": scene_hash, "variant": result.variant, "item": item.key})
    write_png_preview(png, result.rgb)
    (out / ITEMS_DIR).mkdir(exist_ok=True)
    _kill_once_hook(item.key, out)
    record = {
        "item": asdict(item),
        "scene_name": scene.name,
        "scene_hash": scene_hash,
        "variant": result.variant,
        "render_s": round(result.render_s, 6),
        "rendered_at": time.time(),
        "width": scene.camera.width,
        "height": scene.camera.height,
        "files": {p.name: sha256_file(p) for p in (exr, png)},
        "environment": environment(),
        "plan": result.plan.to_dict(),
        "minimal_plans": minimal_plans,
        # Material -> the factor path mode divided its kd and ks by (harness.scene.energy); {} in phong mode.
        "energy": {scale.material: scale.factor for scale in scales},
    }
    write_json_atomic(out / ITEMS_DIR / f"{item.key}.json", record)
    return record


def _kill_once_hook(key: str, out: Path) -> None:
    """Test-only fault injection: see the module docstring."""
    if os.environ.get(KILL_ONCE_ENV) != key:
        return
    try:
        (out / ITEMS_DIR / f"{key}.killed").open("x").close()  # exclusive create: only the first time
    except FileExistsError:
        return
    os.kill(os.getpid(), signal.SIGKILL)


def _record_is_complete(out: Path, item: Item, scene_hash: str) -> dict | None:
    """The item's record when the item is done: a readable record of this configuration and scene content
    whose files are all present and unchanged; ``None`` otherwise (the item is rendered again)."""
    path = out / ITEMS_DIR / f"{item.key}.json"
    try:
        record = json.loads(path.read_text())
    except (OSError, ValueError):  # missing, unreadable, not UTF-8 or not JSON
        return None
    if not isinstance(record, dict) or record.get("scene_hash") != scene_hash:
        return None
    # The scene is identified by its content (the hash), not by how its path was spelled.
    recorded, wanted = record.get("item"), asdict(item)
    if not isinstance(recorded, dict) or {**recorded, "scene": None} != {**wanted, "scene": None}:
        return None
    files = record.get("files")
    if not isinstance(files, dict) or not files:
        return None
    for name, digest in files.items():
        f = out / name
        if not f.is_file() or sha256_file(f) != digest:
            return None
    return record


def plan(scenes: Iterable[str | Path], *, geometries=("analytic",), mode="phong", spp=1) -> list[Item]:
    """The items of a set: every scene in every geometry, in one mode and sample count."""
    return [Item(str(s), g, mode, spp) for s in scenes for g in geometries]


def build(items: list[Item], out_dir: str | Path, *, variant: str = "auto", workers: int = 1,
          executor: str = "local", scheduler: str | None = None,
          progress: Callable[[str, Item, dict | None], None] | None = None,
          attempts: int = ATTEMPTS) -> dict:
    """Build (or resume) a reference set; returns the manifest.

    Parameters
    ----------
    items
        What to render (:func:`plan`); their keys must be unique.
    out_dir
        The set's folder (created if needed).
    variant
        Mitsuba variant.
    workers
        Worker processes (``executor="local"``: ``1`` renders in this process; ``"dask"``: the size of the
        ``LocalCluster``).
    executor
        ``"local"`` or ``"dask"`` (see :mod:`harness.executors`).
    scheduler
        ``executor="dask"`` only: address of a running dask scheduler instead of a ``LocalCluster``.
    progress
        ``progress(event, item, record)``, called with ``"skip"`` for an item already done and ``"done"``
        for an item rendered now.
    attempts
        How many times an item may be lost with a dead worker before the build fails.

    Raises
    ------
    harness.errors.UserError
        For two items of one key, a scene that does not load (a :class:`~harness.errors.SceneError`
        naming the file) or a bad executor, scheduler or worker count.
    harness.executors.WorkerLostError
        When an item's worker died ``attempts`` times. The items finished are kept for the next build.
    """
    from harness.scene import load_scene

    check_executor(executor, scheduler, workers)
    check_keys(items)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    hashes: dict[str, str] = {}
    records: dict[str, dict] = {}
    todo: list[Item] = []
    for item in items:
        if item.scene not in hashes:
            hashes[item.scene] = load_scene(item.scene).content_hash()
        done = _record_is_complete(out, item, hashes[item.scene])
        if done is not None:
            records[item.key] = done
            if progress:
                progress("skip", item, done)
        else:
            todo.append(item)
    for item, record in _run(todo, out, variant=variant, workers=workers, executor=executor,
                             scheduler=scheduler, attempts=attempts):
        records[item.key] = record
        if progress:
            progress("done", item, record)
    manifest = {"format": FORMAT_VERSION, "created": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
                "items": {item.key: records[item.key] for item in items}}
    # Entries of an earlier build that this build did not ask for are kept, so sets can grow. An unreadable
    # manifest is replaced: the records are the truth, the manifest only gathers them.
    try:
        old = _read_manifest(out)["items"]
    except UserError:
        old = {}
    for k, v in old.items():
        manifest["items"].setdefault(k, v)
    write_json_atomic(out / MANIFEST, manifest)
    return manifest


def check_keys(items: list[Item]) -> None:
    """UserError when two items would be written under one key (two scene files of one stem)."""
    seen: dict[str, Item] = {}
    for item in items:
        if item.key in seen:
            raise UserError(f"refs build: items {seen[item.key].scene} and {item.scene} would both be "
                            f"written as {item.key}.exr; give the scene files different names")
        seen[item.key] = item


def check_executor(executor: str, scheduler: str | None, workers: int) -> None:
    if executor not in ("local", "dask"):
        raise UserError(f"--executor: must be 'local' or 'dask', got {executor!r}")
    if scheduler and executor != "dask":
        raise UserError("--scheduler: a dask scheduler address needs --executor dask")
    if workers < 1:
        raise UserError(f"--workers: must be at least 1, got {workers}")


def _run(todo: list[Item], out: Path, *, variant: str, workers: int, executor: str, scheduler: str | None,
         attempts: int):
    if not todo:
        return
    from harness import executors

    # Absolute paths: a worker need not share this process's working directory.
    task = {"out_dir": str(out.resolve()), "variant": variant, "base_dir": os.getcwd()}
    if executor == "dask":
        yield from executors.run_dask(render_item, todo, workers=workers, scheduler=scheduler,
                                      attempts=attempts, **task)
    else:
        if workers > 1:  # a dask cluster's workers are sized by whoever starts them
            task["threads"] = max(1, (os.cpu_count() or 1) // workers)
        yield from executors.run_local(render_item, todo, workers=workers, attempts=attempts, **task)


def _read_manifest(out: Path) -> dict:
    path = out / MANIFEST
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: no manifest (build the set with `harness refs build`)") from None
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: unreadable manifest: {exc}") from None
    if not isinstance(manifest, dict) or not isinstance(manifest.get("items", {}), dict):
        raise UserError(f"{path}: not a reference-set manifest (no 'items' table)")
    return manifest


def finished_items(out: Path) -> list[str]:
    """Keys of the items whose record is in ``out/.items/`` (finished, whether or not in a manifest)."""
    return sorted(p.stem for p in (Path(out) / ITEMS_DIR).glob("*.json"))


@dataclass
class Problem:
    """One thing wrong with a reference set."""

    file: str
    kind: str  # missing | changed | corrupt | stale
    detail: str


def verify(out_dir: str | Path, *, check_scenes: bool = True) -> tuple[dict, list[Problem]]:
    """Check every file of a set against its manifest.

    Kinds of problem: ``missing`` (a listed file is not there), ``corrupt`` (an image that cannot be read,
    e.g. truncated), ``changed`` (readable, but its SHA-256 differs from the manifest's) and ``stale`` (the
    item's scene file now describes another scene, or no longer loads). A scene file that is not there (a
    set copied to another machine) is not checked. A folder with finished items in ``.items/`` but no
    manifest (an interrupted build) has one problem: the manifest is ``missing``.

    Returns
    -------
    tuple
        ``(manifest, problems)``; the set is intact when ``problems`` is empty.
    """
    from harness.imageio import read_image
    from harness.scene import load_scene

    out = Path(out_dir)
    if not (out / MANIFEST).exists() and finished_items(out):
        # An interrupted build: items were rendered, the manifest that gathers them never written.
        keys = finished_items(out)
        return {"items": {}}, [Problem(MANIFEST, "missing", f"the build was interrupted: {ITEMS_DIR}/ holds "
                                       f"{len(keys)} finished item(s) ({', '.join(keys)}) and no manifest "
                                       f"gathers them; run `harness refs build` again to finish the set")]
    manifest = _read_manifest(out)
    problems: list[Problem] = []
    scene_hashes: dict[str, str | UserError] = {}
    for key, record in manifest["items"].items():
        for name, digest in record.get("files", {}).items():
            f = out / name
            if not f.is_file():
                problems.append(Problem(name, "missing", f"listed for item {key}"))
                continue
            try:
                read_image(f)
            except UserError as exc:
                problems.append(Problem(name, "corrupt", str(exc)))
                continue
            actual = sha256_file(f)
            if actual != digest:
                problems.append(Problem(name, "changed",
                                        f"sha256 {actual[:12]}… != manifest {digest[:12]}…"))
        scene_file = record.get("item", {}).get("scene")
        if not (check_scenes and scene_file and os.path.isfile(scene_file)):
            continue
        if scene_file not in scene_hashes:
            try:
                scene_hashes[scene_file] = load_scene(scene_file).content_hash()
            except UserError as exc:
                scene_hashes[scene_file] = exc
        current = scene_hashes[scene_file]
        if isinstance(current, UserError):
            problems.append(Problem(scene_file, "stale", f"scene of item {key} no longer loads: {current}"))
        elif current != record.get("scene_hash"):
            problems.append(Problem(scene_file, "stale", f"scene changed since item {key} was rendered"))
    return manifest, problems


def bench_refs(scenes: Iterable[str | Path], workers: Iterable[int] = (1, 2), executor: str = "local", *,
               geometries: Iterable[str] = ("analytic", "mesh"), variant: str = "auto",
               scheduler: str | None = None, repeat: int = 1) -> dict:
    """Measure how fast reference sets build with each worker count.

    Each build runs in a fresh spawned process, as ``harness refs build`` does: the time is the whole
    :func:`build` into a fresh folder, Mitsuba's import and every worker's start-up included, since that
    is what a user waits for. An untimed build first fills Dr.Jit's on-disk kernel cache, so that no count
    pays for compiling the kernels.

    Parameters
    ----------
    scenes
        Scene files of the set.
    workers
        Worker counts to measure, in order; the first is the baseline of ``speedup``.
    executor, scheduler, variant
        As for :func:`build`.
    geometries
        As for :func:`plan`.
    repeat
        Builds per count; the fastest is kept (the others were slowed by something else).

    Returns
    -------
    dict
        ``items`` (per build), ``executor``, ``runs``: one ``{"workers", "seconds", "images_per_minute",
        "speedup"}`` per count, and ``scaling``: the last count's images per minute over the first's.
    """
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    items = plan(scenes, geometries=tuple(geometries))
    counts = list(workers)
    if not items:
        raise ValueError("scenes: give at least one scene file")
    if not counts or min(counts) < 1:
        raise ValueError(f"workers: give worker counts of at least 1, got {counts}")
    if repeat < 1:
        raise ValueError(f"repeat: must be at least 1, got {repeat}")
    check_executor(executor, scheduler, min(counts))

    def timed(out: Path, n: int, chosen_executor: str) -> float:
        with ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as fresh:
            job = fresh.submit(_timed_build, items, str(out), variant, n, chosen_executor, scheduler)
            return job.result()

    runs = []
    with tempfile.TemporaryDirectory(prefix="harness-bench-refs-") as tmp:
        timed(Path(tmp, "warmup"), 1, "local")
        for n in counts:
            seconds = min(timed(Path(tmp, f"workers{n}-{i}"), n, executor) for i in range(repeat))
            # Unrounded: the CLI formats them; rounded fields would no longer agree with each other.
            runs.append({"workers": n, "seconds": seconds, "images_per_minute": 60.0 * len(items) / seconds})
    for run in runs:
        run["speedup"] = run["images_per_minute"] / runs[0]["images_per_minute"]
    return {"items": len(items), "executor": executor, "runs": runs, "scaling": runs[-1]["speedup"]}


def _timed_build(items: list[Item], out: str, variant: str, workers: int, executor: str,
                 scheduler: str | None) -> float:
    start = time.perf_counter()
    build(items, out, variant=variant, workers=workers, executor=executor, scheduler=scheduler)
    return time.perf_counter() - start
