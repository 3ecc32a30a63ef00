"""Reference sets: a folder of EXR references (+ AOVs, + PNG previews) and a ``manifest.json``.

Layout of ``reference/NAME/``::

    manifest.json          one entry per item: scene file (relative to the set's folder), scene hash,
                           parameters (with the resolution asked for, ``size``), the resolution rendered
                           (``width``, ``height``), versions, variant, spp,
                           render time, SHA-256 of every file of the item, the render plan it was
                           rendered with (``plan``), each backend's minimal plan (``minimal_plans``)
                           and the factor each material's kd and ks were divided by in path mode
                           (``energy``, :mod:`harness.scene.energy`; ``{}`` when none was)
    <item>.exr             RGB + AOV channels (linear float32)
    <item>.png             sRGB preview
    .items/<item>.json     per-item record, written atomically when the item is complete

An item is one scene in one configuration (geometry, mode, spp, and a resolution that replaces the scene
file's own, ``size``, or none). Its scene hash is that of the scene as rendered, at that resolution; ``verify``
and a resumed ``build`` apply the recorded size before they compare it. A record names its scene file relative
to the set's folder (records of format 1, before ``"format": 2``, named it as the build was given it: absolute,
or relative to the working directory; they are still read so). Every file is written to a temporary
name and renamed, and an item's record is written last, so an interrupted build loses at most the items
in flight: ``build`` skips every item whose record, files and scene hash are intact, and merges the
records into the manifest once at the end. ``verify`` detects missing, changed and corrupt files, scenes
edited since their items were rendered, and temporaries left by killed processes; with ``render=True``
it also renders every item again with the current code and compares the images (:func:`verify`).

One build at a time writes a set: ``build`` holds an exclusive lock on ``.build.lock`` in it while it
runs, and removes the set's stray temporaries (``.NAME.XXXXXXXX.tmp``, see :mod:`harness.imageio`) when it
starts and when it ends, interrupted or not. Ctrl-C or SIGTERM stops the workers (:mod:`harness.executors`)
before that, so a set interrupted in any way but SIGKILL is left without temporaries, and any set is left
resumable.

Items are rendered one after the other in this process, in a pool of spawned processes, or on a
dask.distributed cluster (:mod:`harness.executors`); each worker writes its item's files and record, and
only this process writes the manifest. A worker that dies costs only the items in flight, which are
rendered again.

Fault injection (tests only): with ``HARNESS_TEST_KILL_ONCE=KEY`` in its environment, the process rendering
item ``KEY`` kills itself with ``SIGKILL`` after writing the item's images and before its record, the
first time only (the file ``.items/KEY.killed`` records that it happened).
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import signal
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from harness.environment import environment
from harness.errors import ParameterError, UserError
from harness.executors import ATTEMPTS
from harness.jsonio import write_json
from harness.paths import safe_name
from harness.vocabulary import TERMS

MANIFEST = "manifest.json"
ITEMS_DIR = ".items"
#: The file a build locks (``flock``) while it writes the set.
LOCK = ".build.lock"
#: 2: each record says ``"format": 2`` and names its scene file relative to the set's folder (1: as given).
FORMAT_VERSION = 2
#: Environment variable of the fault-injection hook (see the module docstring).
KILL_ONCE_ENV = "HARNESS_TEST_KILL_ONCE"


@dataclass(frozen=True)
class Item:
    """One reference image to build: a scene file in one configuration."""

    scene: str  # path of the scene file
    geometry: str = "analytic"
    mode: str = "phong"
    spp: int = 1
    #: (width, height) replacing the scene file's resolution (:func:`harness.scene.catalog.with_size`); None:
    #: the file's own. Not part of the key: a set holds each scene at one resolution.
    size: tuple[int, int] | None = None

    def load(self, base_dir: str | os.PathLike | None = None):
        """The scene as this item renders it: the file (relative to ``base_dir``, default the working
        directory) at :attr:`size`."""
        from harness.scene import load_scene
        from harness.scene.catalog import with_size

        return with_size(load_scene(Path(base_dir or ".", self.scene)), self.size)

    def to_record(self, out: Path, base_dir: str | os.PathLike | None = None) -> dict:
        """The item as its record in the set ``out`` names it: the scene file relative to ``out``."""
        scene = Path(base_dir or ".", self.scene).resolve()
        return {**asdict(self), "scene": os.path.relpath(scene, Path(out).resolve()),
                "size": list(self.size) if self.size else None}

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
    from harness.scene.energy import energy_conserving

    out = Path(out_dir)
    scene = item.load(base_dir)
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
        "format": FORMAT_VERSION,
        "item": item.to_record(out, base_dir),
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
    write_json(out / ITEMS_DIR / f"{item.key}.json", record)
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
    if not isinstance(recorded, dict):
        return None
    size = recorded.get("size")  # a list in JSON; absent from records written before sizes were recorded
    recorded = {**recorded, "size": tuple(size) if isinstance(size, list) else size}
    if {**recorded, "scene": None} != {**wanted, "scene": None}:
        return None
    files = record.get("files")
    if not isinstance(files, dict) or not files:
        return None
    for name, digest in files.items():
        f = out / name
        if not f.is_file() or sha256_file(f) != digest:
            return None
    return record


def reference_items(scenes: Iterable[str | Path], *, geometries=("analytic",), mode="phong", spp=1,
                    size: tuple[int, int] | None = None, scale: float | None = None) -> list[Item]:
    """The items of a set: every scene in every geometry, in one mode and sample count, at the scene's own
    resolution, at ``size`` (width, height), or at the scene's own times ``scale``
    (:func:`harness.scene.catalog.scaled_size`, recorded as the size it gives).

    Raises
    ------
    harness.errors.ParameterError
        Naming ``size`` or ``scale`` for a bad value, or ``scale`` when both are given
        (:func:`harness.scene.catalog.resized`).
    harness.errors.UserError
        With ``scale``, for a scene that does not load.
    """
    from harness.scene import load_scene
    from harness.scene.catalog import resized

    items = []
    for s in scenes:
        wanted = size
        if size is not None or scale is not None:
            camera = resized(load_scene(s), size=size, scale=scale).camera
            wanted = (camera.width, camera.height)
        items += [Item(str(s), g, mode, spp, wanted) for g in geometries]
    return items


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
        naming the file), a bad executor, scheduler or worker count, or when another build is writing the
        set (it holds :data:`LOCK`).
    harness.executors.WorkerLostError
        When an item's worker died ``attempts`` times. The items finished are kept for the next build.
    KeyboardInterrupt
        On Ctrl-C (and SIGTERM under :func:`harness.interrupts.handled`), once the workers have stopped and
        the temporaries are removed; the items finished are kept.
    """
    check_executor(executor, scheduler, workers)
    check_keys(items)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with _build_lock(out):
        remove_strays(out)  # of an earlier build that was killed
        try:
            return _build(items, out, variant=variant, workers=workers, executor=executor,
                          scheduler=scheduler, progress=progress, attempts=attempts)
        finally:
            # Interrupted, failed or done: our workers have stopped, so any temporary left is a stray. (A task
            # that a remote dask cluster still runs finds its temporary gone, and fails.)
            remove_strays(out)


def _build(items: list[Item], out: Path, *, variant: str, workers: int, executor: str, scheduler: str | None,
           progress: Callable[[str, Item, dict | None], None] | None, attempts: int) -> dict:
    hashes: dict[tuple, str] = {}
    records: dict[str, dict] = {}
    todo: list[Item] = []
    for item in items:
        if (item.scene, item.size) not in hashes:
            hashes[item.scene, item.size] = item.load().content_hash()
        done = _record_is_complete(out, item, hashes[item.scene, item.size])
        if done is not None:
            records[item.key] = done
            if progress:
                progress("skip", item, done)
        else:
            todo.append(item)
    # Closed at once when the loop ends early (Ctrl-C in `progress`): that stops the workers.
    with contextlib.closing(_run(todo, out, variant=variant, workers=workers, executor=executor,
                                 scheduler=scheduler, attempts=attempts)) as rendered:
        for item, record in rendered:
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
    write_json(out / MANIFEST, manifest)
    return manifest


def check_keys(items: list[Item]) -> None:
    """UserError when two items would be written under one key (two scene files of one stem)."""
    seen: dict[str, Item] = {}
    for item in items:
        if item.key in seen:
            raise UserError(f"refs build: items {seen[item.key].scene} and {item.scene} would both be "
                            f"written as {item.key}.exr; give the scene files different names")
        seen[item.key] = item


@contextlib.contextmanager
def _build_lock(out: Path) -> Iterator[None]:
    """Hold the set's build lock inside the block, or raise UserError when another build holds it. The lock
    goes with the process that holds it, however it ends."""
    descriptor = os.open(out / LOCK, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(descriptor, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise UserError(f"{out}: another `harness refs build` is writing this set (it holds {out / LOCK}); "
                            "wait for it to finish") from None
        yield
    finally:
        os.close(descriptor)


def _build_running(out: Path) -> bool:
    """Whether a build holds the set's lock now."""
    try:
        descriptor = os.open(out / LOCK, os.O_RDONLY)
    except FileNotFoundError:
        return False
    try:
        fcntl.flock(descriptor, fcntl.LOCK_SH | fcntl.LOCK_NB)
    except BlockingIOError:
        return True
    finally:
        os.close(descriptor)  # also releases the shared lock
    return False


def strays(out: Path) -> list[Path]:
    """The temporaries of atomic writes (:func:`harness.atomic.is_temporary`) in the set and its records'
    folder: left by processes killed while writing, when no build is running."""
    from harness.atomic import is_temporary

    return sorted(f for folder in (out, out / ITEMS_DIR) if folder.is_dir()
                  for f in folder.iterdir() if is_temporary(f.name) and f.is_file())


def remove_strays(out: Path) -> None:
    """Delete the set's :func:`strays`; only while holding its build lock, so that they are no other
    build's writes in progress."""
    for f in strays(out):
        f.unlink(missing_ok=True)


def check_executor(executor: str, scheduler: str | None, workers: int) -> None:
    if executor not in ("local", "dask"):
        raise ParameterError("executor", f"must be 'local' or 'dask', got {executor!r}")
    if scheduler and executor != "dask":
        raise ParameterError("scheduler", "a dask scheduler address needs the dask executor")
    if workers < 1:
        raise ParameterError("workers", f"must be at least 1, got {workers}")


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


def recorded_scene_file(out: str | Path, record: dict) -> str | None:
    """The scene file of an item's ``record`` in the set ``out``, as a path from the working directory: a
    record of format 2 names it relative to the set's folder, an older one as its build was given it."""
    item = record.get("item")
    scene = item.get("scene") if isinstance(item, dict) else None
    if not isinstance(scene, str) or not scene:
        return None
    version = record.get("format")
    if not (isinstance(version, int) and version >= 2):
        return scene
    return os.path.normpath(os.path.join(out, scene))


def recorded_size(record: dict) -> tuple[int, int] | None:
    """The resolution an item's ``record`` was asked to render at instead of its scene file's; None: the file's
    own (also for records from before sizes were recorded)."""
    item = record.get("item")
    size = item.get("size") if isinstance(item, dict) else None
    return (int(size[0]), int(size[1])) if isinstance(size, list) and len(size) == 2 else None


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
    kind: str  # missing | changed | corrupt | stale | stray | differs
    detail: str


def verify(out_dir: str | Path, *, check_scenes: bool = True, render: bool = False) -> tuple[dict, list[Problem]]:
    """Check every file of a set against its manifest, and with ``render`` every image against the code.

    Kinds of problem: ``missing`` (a listed file is not there), ``corrupt`` (an image that cannot be read,
    e.g. truncated), ``changed`` (readable, but its SHA-256 differs from the manifest's), ``stale`` (the
    item's scene file now describes another scene, or no longer loads) and ``stray`` (a temporary left by a
    process killed while writing the set, when no build is running; the next build removes it). A scene
    file that is not there (a set copied to another machine) is not checked. A folder with finished items in
    ``.items/`` but no manifest (an interrupted build) has one problem: the manifest is ``missing``.

    With ``render``, each item whose EXR is readable and whose scene file is current is rendered again with
    the current code, in its record's geometry, mode, sample count and variant, and judged against its EXR by
    the error model (:func:`_render_differences`): ``differs`` names the item, the quantity and how it
    differs. An item whose scene file is not there is ``missing`` then (it cannot be rendered).

    Returns
    -------
    tuple
        ``(manifest, problems)``; the set is intact when ``problems`` is empty.
    """
    from harness.imageio import read_image

    out = Path(out_dir)
    if not (out / MANIFEST).exists() and finished_items(out):
        # An interrupted build: items were rendered, the manifest that gathers them never written.
        keys = finished_items(out)
        return {"items": {}}, [Problem(MANIFEST, "missing", f"the build was interrupted: {ITEMS_DIR}/ holds "
                                       f"{len(keys)} finished item(s) ({', '.join(keys)}) and no manifest "
                                       f"gathers them; run `harness refs build` again to finish the set")]
    manifest = _read_manifest(out)
    problems: list[Problem] = []
    scenes: dict[tuple, object] = {}  # (scene file, size) -> its scene, or the UserError of loading it
    for key, record in manifest["items"].items():
        readable = set()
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
            readable.add(name)
            actual = sha256_file(f)
            if actual != digest:
                problems.append(Problem(name, "changed",
                                        f"sha256 {actual[:12]}… != manifest {digest[:12]}…"))
        scene_file = recorded_scene_file(out, record)
        present = bool(scene_file) and os.path.isfile(scene_file)
        if render and not present:
            problems.append(Problem(str(scene_file), "missing",
                                    f"scene file of item {key} is not there: cannot render it again"))
        if not (check_scenes and present):
            continue
        size = recorded_size(record)
        if (scene_file, size) not in scenes:
            try:
                scenes[scene_file, size] = Item(scene_file, size=size).load()
            except UserError as exc:
                scenes[scene_file, size] = exc
        scene = scenes[scene_file, size]
        if isinstance(scene, UserError):
            problems.append(Problem(scene_file, "stale", f"scene of item {key} no longer loads: {scene}"))
        elif scene.content_hash() != record.get("scene_hash"):
            problems.append(Problem(scene_file, "stale", f"scene changed since item {key} was rendered"))
        elif render and f"{key}.exr" in readable:
            problems += _render_differences(out / f"{key}.exr", key, record, scene)
    if not _build_running(out):  # while one is, its temporaries are its writes in progress
        problems += [Problem(str(f.relative_to(out)), "stray",
                             f"temporary of an interrupted write ({f.stat().st_size} bytes); the next "
                             "`harness refs build` of the set removes it") for f in strays(out)]
    return manifest, problems


def _render_differences(exr: Path, key: str, record: dict, scene) -> list[Problem]:
    """Render item ``key`` again and compare it with ``exr``, judged by the error model (one ``differs`` per
    quantity out of bounds).

    Both are renders of correct float32 code (:mod:`harness.shading.error_model`, Mitsuba's precision): the same
    pixels hit the same objects (``object_id`` exactly), their hit points lie within
    :func:`~harness.shading.error_model.hit_point_error` of each other, and their normals within the change of
    the committed normal field over that distance (its largest change to a neighbouring pixel per unit of
    distance, from the committed image itself) plus two normalisations. In phong mode each term rendered now
    must lie in the model's interval of the oracle at the committed hit point, with the measured distance
    between the two hit points and normals as input uncertainty, widened by its own interval's width (and the
    shadow rays' uncertainty): a change in the physics falls outside, rounding does not. Path mode, a sum of
    spp samples from the same seeds, may differ in the summation's order only: spp·u of the peak.
    """
    from harness.imageio import aov, read_exr
    from harness.mitsuba.render import render_scene
    from harness.shading import error_model as E
    from harness.shading.visibility import uncertain_visibility

    item = record["item"]
    result = render_scene(scene, geometry=item["geometry"], mode=item["mode"], spp=item["spp"],
                          variant=record.get("variant", "auto"))
    committed = read_exr(exr)
    if committed["R"].shape != result.rgb.shape[:2]:
        return [Problem(exr.name, "differs", f"item {key}: {committed['R'].shape[::-1]} pixels in the file, "
                                             f"{result.rgb.shape[1::-1]} rendered now")]
    try:
        old = {name: aov(committed, name).astype(np.float64) for name in result.aovs}
    except KeyError as exc:
        return [Problem(exr.name, "differs", f"item {key}: the file lacks a channel rendered now ({exc})")]
    old["rgb"] = np.stack([committed[c] for c in "RGB"], axis=-1).astype(np.float64)
    new = {name: np.asarray(v, dtype=np.float64) for name, v in result.aovs.items()} | {"rgb": result.rgb}

    ids_old, ids_new = np.rint(old["object_id"]).astype(np.int64), np.rint(new["object_id"]).astype(np.int64)
    if (ids_old != ids_new).any():
        y, x = np.argwhere(ids_old != ids_new)[0]
        return [Problem(exr.name, "differs", f"item {key}, object_id: {int((ids_old != ids_new).sum())} pixels hit "
                                             f"another object than in the file; e.g. (x={x}, y={y}): rendered "
                                             f"{ids_new[y, x]}, file {ids_old[y, x]}")]
    covered = ids_old > 0
    problems = []
    eye = np.asarray(scene.camera.origin, dtype=np.float64)
    p_old, p_new = old["position"][covered], new["position"][covered]
    n_old, n_new = old["normal"][covered], new["normal"][covered]
    apart = np.linalg.norm(p_new - p_old, axis=1)
    allowed = E.hit_point_error(p_old, n_old, eye)
    over = np.zeros(covered.shape, dtype=bool)
    over[covered] = apart > allowed
    if over.any():
        problems.append(Problem(exr.name, "differs", f"item {key}, position: {int(over.sum())} hit points moved "
                                                     f"beyond float32 rounding (largest {apart.max():.3g})"))
    turned = np.linalg.norm(n_new - n_old, axis=1)
    turn_allowed = 2 * E.NORMALIZE_ULPS * E.MITSUBA.u + _normal_change_rate(old["normal"], old["position"],
                                                                           ids_old)[covered] * allowed
    if (turned > turn_allowed).any():
        problems.append(Problem(exr.name, "differs", f"item {key}, normal: {int((turned > turn_allowed).sum())} "
                                                     f"normals turned beyond rounding (largest {turned.max():.3g})"))
    if item["mode"] != "phong":
        peak = max(float(np.abs(old["rgb"]).max()), float(np.abs(new["rgb"]).max()))
        bound = item["spp"] * E.UNIT_ROUNDOFF["float32"] * peak
        difference = np.abs(new["rgb"] - old["rgb"]).max(axis=-1)
        if (difference > bound).any():
            problems.append(Problem(exr.name, "differs", f"item {key}, rgb: {int((difference > bound).sum())} "
                                                         f"pixels differ by more than {bound:.3g} (largest "
                                                         f"{difference.max():.3g})"))
        return problems
    visibility = uncertain_visibility(scene, geometry=item["geometry"])
    index = ids_old[covered] - 1
    at_old = E.term_bounds(scene, p_old, n_old, index, E.MITSUBA, position_error=apart, normal_error=turned,
                           visibility=visibility)
    own = E.term_bounds(scene, p_new, n_new, index, E.MITSUBA, visibility=visibility)
    for k, term in enumerate(TERMS):
        values = new[term][covered]
        low, high = at_old.low[:, k] - own.width[:, k], at_old.high[:, k] + own.width[:, k]
        out = ((values < low) | (values > high)).any(axis=-1)
        if out.any():
            worst = int(np.argmax(np.where(out, np.abs(values - old[term][covered]).max(axis=-1), -1.0)))
            was = old[term][covered][worst]
            problems.append(Problem(exr.name, "differs", f"item {key}, {term}: {int(out.sum())} pixels outside "
                                    f"the error model's interval around the file's values; e.g. rendered "
                                    f"{values[worst].round(9).tolist()}, file {was.round(9).tolist()}, "
                                    f"allowed [{low[worst].round(9).tolist()}, {high[worst].round(9).tolist()}]"))
    rounding = 1 + 2 * E.UNIT_ROUNDOFF["float32"]  # the image is the sum of its terms, rounded twice
    total_low = (at_old.low - own.width).sum(axis=1) / rounding
    total_high = (at_old.high + own.width).sum(axis=1) * rounding
    rgb = new["rgb"][covered]
    out = ((rgb < total_low) | (rgb > total_high)).any(axis=-1)
    if out.any():
        problems.append(Problem(exr.name, "differs", f"item {key}, rgb: {int(out.sum())} pixels outside the sum of "
                                                     f"the terms' intervals"))
    if (new["rgb"][~covered] != 0).any() or (old["rgb"][~covered] != 0).any():
        problems.append(Problem(exr.name, "differs", f"item {key}, rgb: the background is not black"))
    return problems


def _normal_change_rate(normal: np.ndarray, position: np.ndarray, ids: np.ndarray) -> np.ndarray:
    """(H, W): the largest |Δnormal| / |Δposition| to a 4-neighbour on the same object (0 where there is none)."""
    rate = np.zeros(ids.shape)
    for axis in (0, 1):
        for shift in (1, -1):
            n2, p2, i2 = (np.roll(a, shift, axis=axis) for a in (normal, position, ids))
            same = (i2 == ids) & (ids > 0)
            edge = np.zeros(ids.shape, dtype=bool)
            index = [slice(None)] * 2
            index[axis] = 0 if shift == 1 else -1
            edge[tuple(index)] = True  # np.roll wraps around: the first row or column has no such neighbour
            with np.errstate(divide="ignore", invalid="ignore"):
                r = np.linalg.norm(n2 - normal, axis=-1) / np.linalg.norm(p2 - position, axis=-1)
            rate = np.maximum(rate, np.where(same & ~edge & np.isfinite(r), r, 0.0))
    return rate


