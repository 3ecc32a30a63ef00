"""Checking a reference set: every file against its manifest, every scene against its hash, and with
``render=True`` every image against the current code (:mod:`harness.refs.judge`)."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from harness.errors import UserError
from harness.refs.judge import render_differences
from harness.refs.lock import LOCK, build_running, strays
from harness.refs.manifest import (
    ITEMS_DIR,
    MANIFEST,
    Item,
    finished_items,
    read_manifest,
    recorded_scene_file,
    recorded_size,
    sha256_file,
)


@dataclass
class Problem:
    """One thing wrong with a reference set."""

    file: str
    kind: str  # missing | changed | corrupt | stale | unchecked | stray | differs
    detail: str


def verify(out_dir: str | Path, *, render: bool = False) -> tuple[dict, list[Problem]]:
    """Check every file of a set against its manifest, and with ``render`` every image against the code.

    Kinds of problem: ``missing`` (a listed file is not there), ``corrupt`` (an image that cannot be read,
    e.g. truncated), ``changed`` (readable, but its SHA-256 differs from the manifest's), ``stale`` (the
    item's scene file now describes another scene, or no longer loads) and ``stray`` (a temporary left by a
    process killed while writing the set, when no build is running; the next build removes it), and
    ``unchecked`` (the item's scene file is not there, e.g. a set copied without its scenes: whether the item is
    current cannot be told, and a check not made is never reported as passed). A folder with finished items in
    ``.items/``, or a build's traces and none finished, but no manifest (an interrupted build) has one problem: the
    manifest is ``missing``.

    With ``render``, each item whose EXR is readable and whose scene file is current is rendered again with
    the current code, in its record's geometry, mode, sample count and variant, and judged against its EXR by
    the error model (:mod:`harness.refs.judge`): ``differs`` names the item, the quantity and how it differs.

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
    if not (out / MANIFEST).exists() and ((out / ITEMS_DIR).is_dir() or (out / LOCK).exists()):
        # A build's traces and nothing finished: interrupted before its first item, not a folder of no set.
        return {"items": {}}, [Problem(MANIFEST, "missing", "the build was interrupted before any item finished; "
                                                            "run `harness refs build` again")]
    manifest = read_manifest(out)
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
        if not (scene_file and os.path.isfile(scene_file)):
            # Whether the images are still those of their scene is unknown: never "ok" for a check not made.
            again = " nor rendered again" if render else ""
            problems.append(Problem(str(scene_file or key), "unchecked",
                                    f"not checked: the scene file of item {key} is not there, so the item was not "
                                    f"compared with its scene{again}"))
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
            exr = out / f"{key}.exr"
            problems += [Problem(exr.name, "differs", d) for d in render_differences(exr, key, record, scene)]
    if not build_running(out):  # while one is, its temporaries are its writes in progress
        problems += [Problem(str(f.relative_to(out)), "stray",
                             f"temporary of an interrupted write ({f.stat().st_size} bytes); the next "
                             "`harness refs build` of the set removes it") for f in strays(out)]
    return manifest, problems
