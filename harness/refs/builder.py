"""Building a reference set, or resuming one: which items, which are done, rendering the rest, the manifest.

Every file is written to a temporary name and renamed, and an item's record is written last, so an
interrupted build loses at most the items in flight: :func:`build` skips every item whose record, files and
scene hash are intact (:func:`harness.refs.manifest.complete_record`), and merges the records into the manifest
once at the end. It holds the set's build lock while it runs and removes the set's stray temporaries
(:mod:`harness.refs.lock`). Ctrl-C or SIGTERM stops the workers (:mod:`harness.executors`) before that, so a
set interrupted in any way but SIGKILL is left without temporaries or lock file, and any set is left
resumable; a build that fails before its first item leaves nothing, not even the folder it created.

Items are rendered one after the other in this process, in a pool of spawned processes, or on a
dask.distributed cluster (:mod:`harness.executors`); each worker writes its item's files and record
(:func:`harness.refs.worker.render_item`), and only this process writes the manifest. A worker that dies costs
only the items in flight, which are rendered again.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from harness.errors import ParameterError, UserError
from harness.executors import ATTEMPTS
from harness.jsonio import write_json
from harness.refs.lock import building
from harness.refs.manifest import FORMAT_VERSION, ITEMS_DIR, MANIFEST, Item, complete_record, read_manifest
from harness.refs.worker import render_item
from harness.registry import DEFAULT_INTEGRATOR_MODE


def _at_current_scene_file(out: Path, item: Item, record: dict) -> dict:
    """A done item's record naming the scene file it was found done for: the same content (its hash matched)
    may lie elsewhere now (another checkout or install, a moved folder), and verifying the set compares each item
    with the file its record names. The record is rewritten only where that changes."""
    current = item.to_record(out)
    if record.get("format") == FORMAT_VERSION and record["item"].get("scene") == current["scene"]:
        return record
    record = {**record, "format": FORMAT_VERSION, "item": {**record["item"], "scene": current["scene"]}}
    write_json(out / ITEMS_DIR / f"{item.key}.json", record)
    return record


def reference_items(scenes: Iterable[str | Path], *, geometries=("analytic",), mode=DEFAULT_INTEGRATOR_MODE, spp=1,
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
        What to render (:func:`reference_items`); their keys must be unique.
    out_dir
        The set's folder (created if needed, and removed again when the build fails and leaves it empty).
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
        naming the file), a bad executor, worker count or scheduler (one that cannot be reached), or when
        another build is writing the set (it holds :data:`harness.refs.lock.LOCK`).
    harness.executors.WorkerLostError
        When an item's worker died ``attempts`` times. The items finished are kept for the next build.
    KeyboardInterrupt
        On Ctrl-C (and SIGTERM under :func:`harness.interrupts.handled`), once the workers have stopped and
        the temporaries are removed; the items finished are kept.
    """
    check_executor(executor, scheduler, workers)
    check_keys(items)
    out = Path(out_dir)
    with building(out):
        return _build(items, out, variant=variant, workers=workers, executor=executor, scheduler=scheduler,
                      progress=progress, attempts=attempts)


def _build(items: list[Item], out: Path, *, variant: str, workers: int, executor: str, scheduler: str | None,
           progress: Callable[[str, Item, dict | None], None] | None, attempts: int) -> dict:
    hashes: dict[tuple, str] = {}
    records: dict[str, dict] = {}
    todo: list[Item] = []
    for item in items:
        if (item.scene, item.size) not in hashes:
            hashes[item.scene, item.size] = item.load().content_hash()
        done = complete_record(out, item, hashes[item.scene, item.size])
        if done is not None:
            records[item.key] = done = _at_current_scene_file(out, item, done)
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
        old = read_manifest(out)["items"]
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
