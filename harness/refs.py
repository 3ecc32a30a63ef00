"""Reference sets: a folder of EXR references (+ AOVs, + PNG previews) and a ``manifest.json``.

Layout of ``reference/NAME/``::

    manifest.json          one entry per item: scene hash, parameters, versions, variant, spp,
                           render time, SHA-256 of every file of the item, the render plan it was
                           rendered with (``plan``) and each backend's minimal plan (``minimal_plans``)
    <item>.exr             RGB + AOV channels (linear float32)
    <item>.png             sRGB preview
    .items/<item>.json     per-item record, written atomically when the item is complete

An item is one scene in one configuration (geometry, mode, spp). Every file is written to a temporary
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
import platform
import signal
import tempfile
import time
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from pathlib import Path

from harness.errors import UserError
from harness.executors import ATTEMPTS

MANIFEST = "manifest.json"
ITEMS_DIR = ".items"
#: The file a build locks (``flock``) while it writes the set.
LOCK = ".build.lock"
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
        stem = Path(self.scene).stem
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

    out = Path(out_dir)
    scene = load_scene(Path(base_dir or ".", item.scene))
    if threads:
        import drjit as dr

        dr.set_thread_count(threads)
    result = render_scene(scene, geometry=item.geometry, mode=item.mode, spp=item.spp, variant=variant)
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
        naming the file), a bad executor, scheduler or worker count, or when another build is writing the
        set (it holds :data:`LOCK`).
    harness.executors.WorkerLostError
        When an item's worker died ``attempts`` times. The items finished are kept for the next build.
    KeyboardInterrupt
        On Ctrl-C (and SIGTERM under :func:`harness.interrupts.handled`), once the workers have stopped and
        the temporaries are removed; the items finished are kept.
    """
    _check_executor(executor, scheduler, workers)
    seen: dict[str, Item] = {}
    for item in items:
        if item.key in seen:
            raise UserError(f"refs build: items {seen[item.key].scene} and {item.scene} would both be "
                            f"written as {item.key}.exr; give the scene files different names")
        seen[item.key] = item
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
    from harness.scene import load_scene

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
    write_json_atomic(out / MANIFEST, manifest)
    return manifest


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
    """The temporaries of atomic writes (:func:`harness.imageio.is_temporary`) in the set and its records'
    folder: left by processes killed while writing, when no build is running."""
    from harness.imageio import is_temporary

    return sorted(f for folder in (out, out / ITEMS_DIR) if folder.is_dir()
                  for f in folder.iterdir() if is_temporary(f.name) and f.is_file())


def remove_strays(out: Path) -> None:
    """Delete the set's :func:`strays`; only while holding its build lock, so that they are no other
    build's writes in progress."""
    for f in strays(out):
        f.unlink(missing_ok=True)


def _check_executor(executor: str, scheduler: str | None, workers: int) -> None:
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


@dataclass
class Problem:
    """One thing wrong with a reference set."""

    file: str
    kind: str  # missing | changed | corrupt | stale | stray | differs
    detail: str


#: ``verify(render=True)``: how far a value rendered again may lie from the committed one, in units of float32
#: rounding (u = 2**-24, the relative error of one operation), before the amplification by the scene's
#: exponents; :func:`render_tolerance` has the error model.
RENDER_ULPS = 16


def render_tolerance(scene) -> float:
    """The largest difference between two renders of one item by correct code, relative to the peak
    (largest magnitude) of the channel group compared (``R, G, B``; ``diffuse.R, .G, .B``; ``position.X,
    .Y, .Z``; ``depth``; …).

    What may differ between them is not the model but how its float32 arithmetic is carried out: another
    LLVM or Dr.Jit version fusing or ordering operations differently, another instruction set, a plugin
    rewritten into an equal formula (``exp(n log1p(x))`` for ``pow``). The error model:

    - each shaded value is ``E (kd cos theta + ks cos^n alpha)`` (+ ``ka Ia``), with ``E`` the light's
      intensity times its attenuation (and a spot light's falloff ``cos^e psi``). Every cosine and every
      attenuation comes out of about a dozen float32 operations on the scene's numbers (the hit point and
      its normal, the light and view directions and their normalisation, the mirror direction, a dot
      product; the squared distance, the attenuation polynomial, a division), each off by at most ``u``:
      :data:`RENDER_ULPS` = 16 of them, relative to the value's scale;
    - an exponent amplifies the error of its cosine: ``d(cos^n alpha) = n cos^(n-1) alpha d(cos alpha)``,
      at most ``n d(cos alpha)`` of the term's peak ``E ks``; the same for a spot light's ``e``; every other
      factor enters once. So the tolerance is ``RENDER_ULPS (1 + n + e) u``, with ``n`` the largest exponent
      of a material with a specular term and ``e`` the largest spot exponent of the scene;
    - Dr.Jit's ``exp`` and ``log1p`` are float32 polynomials good to a couple of ``u``; in
      ``s = exp(n log1p(x))`` their errors give ``s`` an absolute error of at most ``2u s |ln s| <= 2u/e`` of
      its peak (``s |ln s| <= 1/e``): inside the same budget;
    - the geometry AOVs (position, normal, depth) carry the same few ``u`` of their own scale, well inside;
      ``object_id`` is compared exactly: a ray that hits another surface is a difference, not rounding. (So
      is a ray that grazes a silhouette or a shadow's edge and flips between hit and miss on another
      platform: it is reported, and the set wants rendering again there.)
    """
    exponents = [mat.n for mat in scene.materials.values() if max(mat.ks) > 0]
    spots = [light.exponent for light in scene.lights if getattr(light, "type", None) == "spot"]
    return RENDER_ULPS * (1 + max(exponents, default=0.0) + max(spots, default=0.0)) * 2.0**-24


def verify(out_dir: str | Path, *, check_scenes: bool = True, render: bool = False) -> tuple[dict, list[Problem]]:
    """Check every file of a set against its manifest, and with ``render`` every image against the code.

    Kinds of problem: ``missing`` (a listed file is not there), ``corrupt`` (an image that cannot be read,
    e.g. truncated), ``changed`` (readable, but its SHA-256 differs from the manifest's), ``stale`` (the
    item's scene file now describes another scene, or no longer loads) and ``stray`` (a temporary left by a
    process killed while writing the set, when no build is running; the next build removes it). A scene
    file that is not there (a set copied to another machine) is not checked.

    With ``render``, each item whose EXR is readable and whose scene file is current is rendered again with
    the current code, in its record's geometry, mode, sample count and variant, and compared with its EXR,
    channel by channel (RGB and every AOV): ``differs`` names the item, the channel, the worst pixel and the
    size of its difference, when that exceeds :func:`render_tolerance` of the channel group's peak. An item
    whose scene file is not there is ``missing`` then (it cannot be rendered).

    Returns
    -------
    tuple
        ``(manifest, problems)``; the set is intact when ``problems`` is empty.
    """
    from harness.imageio import read_image
    from harness.scene import load_scene

    out = Path(out_dir)
    manifest = _read_manifest(out)
    problems: list[Problem] = []
    scenes: dict[str, object] = {}  # scene file -> its scene, or the UserError of loading it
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
        scene_file = record.get("item", {}).get("scene")
        present = bool(scene_file) and os.path.isfile(scene_file)
        if render and not present:
            problems.append(Problem(str(scene_file), "missing",
                                    f"scene file of item {key} is not there: cannot render it again"))
        if not (check_scenes and present):
            continue
        if scene_file not in scenes:
            try:
                scenes[scene_file] = load_scene(scene_file)
            except UserError as exc:
                scenes[scene_file] = exc
        scene = scenes[scene_file]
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


def _channel_group(name: str) -> str:
    """The group whose peak scales a channel's tolerance: ``R, G, B`` together, ``name.*`` together."""
    return "RGB" if name in ("R", "G", "B") else name.split(".")[0]


def _render_differences(exr: Path, key: str, record: dict, scene) -> list[Problem]:
    """Render item ``key`` again and compare it with ``exr``: one ``differs`` per channel out of tolerance."""
    import numpy as np

    from harness.imageio import read_exr, split_aovs
    from harness.mitsuba.render import render_scene

    item = record["item"]
    result = render_scene(scene, geometry=item["geometry"], mode=item["mode"], spp=item["spp"],
                          variant=record.get("variant", "auto"))
    rendered = {c: result.rgb[..., i] for i, c in enumerate("RGB")} | split_aovs(result.aovs)
    committed = read_exr(exr)
    if set(rendered) != set(committed):
        return [Problem(exr.name, "differs", f"item {key}: channels {sorted(committed)} in the file, "
                                             f"{sorted(rendered)} rendered now")]
    if committed["R"].shape != rendered["R"].shape:
        return [Problem(exr.name, "differs", f"item {key}: {committed['R'].shape[::-1]} pixels in the file, "
                                             f"{rendered['R'].shape[::-1]} rendered now")]
    tolerance = render_tolerance(scene)
    peaks: dict[str, float] = {}
    for name in committed:
        group = _channel_group(name)
        peak = max(float(np.max(np.abs(committed[name]))), float(np.max(np.abs(rendered[name]))))
        peaks[group] = max(peaks.get(group, 0.0), peak)
    problems = []
    for name in committed:
        old, new = committed[name].astype(np.float64), rendered[name].astype(np.float64)
        difference = np.abs(new - old)
        difference[np.isnan(old) != np.isnan(new)] = np.inf  # NaN == NaN counts as equal
        difference[np.isnan(old) & np.isnan(new)] = 0.0
        allowed = 0.0 if name == "object_id" else tolerance * peaks[_channel_group(name)]
        over = difference > allowed
        if not over.any():
            continue
        y, x = np.unravel_index(np.argmax(difference), difference.shape)
        problems.append(Problem(exr.name, "differs",
                                f"item {key}, channel {name}: worst pixel (x={x}, y={y}) rendered {new[y, x]:.9g}, "
                                f"file {old[y, x]:.9g}, |difference| {difference[y, x]:.3g} > tolerance "
                                f"{allowed:.3g} ({tolerance:.3g} of the peak {peaks[_channel_group(name)]:.3g}); "
                                f"{int(over.sum())} pixels over"))
    return problems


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
    _check_executor(executor, scheduler, min(counts))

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
