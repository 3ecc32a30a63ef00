"""What a reference set holds on disk: its layout, the items, their records and the manifest that gathers them.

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
and a resumed ``build`` apply the recorded size before they compare it. A record names its scene file
relative to the set's folder (records of format 1, before ``"format": 2``, named it as the build was given it:
absolute, or relative to the working directory; they are still read so). The records are the truth, the
manifest only gathers them.
"""

from __future__ import annotations

import hashlib
import json
import os
from dataclasses import asdict, dataclass
from pathlib import Path

from harness.errors import UserError
from harness.paths import safe_name
from harness.registry import DEFAULT_INTEGRATOR_MODE, integrator_mode

MANIFEST = "manifest.json"
ITEMS_DIR = ".items"
#: 2: each record says ``"format": 2`` and names its scene file relative to the set's folder (1: as given).
FORMAT_VERSION = 2


@dataclass(frozen=True)
class Item:
    """One reference image to build: a scene file in one configuration."""

    scene: str  # path of the scene file
    geometry: str = "analytic"
    mode: str = DEFAULT_INTEGRATOR_MODE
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
        if self.mode != DEFAULT_INTEGRATOR_MODE:
            suffix += f"@{self.mode}{self.spp}"
        return stem + suffix


def sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def complete_record(out: Path, item: Item, scene_hash: str) -> dict | None:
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
    recorded = {**recorded, "size": tuple(size) if isinstance(size, list) else size,
                "mode": integrator_mode(recorded.get("mode"))}  # as the mode is called now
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


def read_manifest(out: Path) -> dict:
    """The set's manifest; UserError when it is missing, unreadable or not a manifest."""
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
