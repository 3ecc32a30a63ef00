"""Validation of the report model (schema in :mod:`harness.report`); every error names the bad key path."""

from __future__ import annotations

import numbers
import re
from collections.abc import Mapping
from datetime import datetime
from pathlib import Path, PurePosixPath
from typing import Any
from urllib.parse import urlsplit

import numpy as np
from PIL import Image

#: ``id`` of the report's own sections; a custom section may not reuse them (the TOC links would collide).
RESERVED_IDS = frozenset({"contents", "summary", "scenes", "metrics", "reference-set", "environment"})
#: Prefix of scene section ids (``scene-<slug of the name>``), reserved for scenes.
SCENE_ID_PREFIX = "scene-"

_SECTION_ID = re.compile(r"[a-z][a-z0-9_-]*")
_SHA256 = re.compile(r"[0-9a-f]{64}")
_BETTER = ("lower", "higher")
_VIEWER_KEY = re.compile(r"[A-Za-z0-9][A-Za-z0-9_-]*")


def is_number(value: Any) -> bool:
    """Whether ``value`` is shown as a number (right-aligned): a real number that is not a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool | np.bool_)


def is_scalar(value: Any) -> bool:
    """Whether ``value`` can fill a table cell: ``None``, a bool, a real number or a string."""
    return value is None or isinstance(value, bool | np.bool_ | str) or is_number(value)


def slug(text: str) -> str:
    """Lower-case ``text`` with every run of other characters than ``a-z0-9`` turned into one ``-``."""
    return re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "unnamed"


def scene_id(name: str) -> str:
    """The section id of the scene called ``name``."""
    return SCENE_ID_PREFIX + slug(name)


def flatten_metrics(row: Mapping[str, Any]) -> dict[str, Any]:
    """One mask's metrics without ``count``, each dict-valued metric spread over ``metric.key`` columns."""
    flat: dict[str, Any] = {}
    for name, value in row.items():
        if name == "count":
            continue
        if isinstance(value, Mapping):
            flat.update({f"{name}.{key}": item for key, item in value.items()})
        else:
            flat[name] = value
    return flat


def validate_model(model: Mapping[str, Any], out_dir: str | Path | None = None) -> None:
    """Check a report model against the schema of :mod:`harness.report`.

    Parameters
    ----------
    model
        The report model.
    out_dir
        The report folder. When given, every path in the model must also name an existing file in it, and
        every image path a readable raster image (PNG or JPEG).

    Raises
    ------
    ValueError
        For a missing or unknown key, a value of the wrong type, a path that is absolute, a URL or leaves
        the report folder, a missing or unreadable file, a table row of the wrong length or a duplicate
        section id.
        The message starts with the key path, e.g. ``model.scenes[0].renders[2].png: ...``.
    """
    _Checker(None if out_dir is None else Path(out_dir)).model(model)


class _Checker:
    def __init__(self, out_dir: Path | None):
        self.out_dir = out_dir
        self.ids: dict[str, str] = {}
        self.viewer_keys: set[str] = set()
        # (anchor, where) of each table row's link, checked once every section id is known.
        self.anchors: list[tuple[str, str]] = []

    def model(self, model: Any) -> None:
        where = "model"
        _keys(
            model,
            where,
            required={"title"},
            optional={
                "subtitle",
                "generated",
                "intro",
                "environment",
                "reference_set",
                "summary",
                "metrics",
                "scenes",
                "scenes_title",
                "sections",
            },
        )
        _string(model["title"], f"{where}.title", nonempty=True)
        if "subtitle" in model:
            _string(model["subtitle"], f"{where}.subtitle")
        if "generated" in model:
            self.generated(model["generated"], f"{where}.generated")
        if "intro" in model:
            _string(model["intro"], f"{where}.intro")
        if "environment" in model:
            self.environment(model["environment"], f"{where}.environment")
        if "reference_set" in model:
            self.reference_set(model["reference_set"], f"{where}.reference_set")
        if "summary" in model:
            self.table(model["summary"], f"{where}.summary")
        if "metrics" in model:
            self.metric_info(model["metrics"], f"{where}.metrics")
        for index, scene in enumerate(_list(model.get("scenes", []), f"{where}.scenes")):
            self.scene(scene, f"{where}.scenes[{index}]")
        if "scenes_title" in model:
            _string(model["scenes_title"], f"{where}.scenes_title", nonempty=True)
        for index, section in enumerate(_list(model.get("sections", []), f"{where}.sections")):
            self.section(section, f"{where}.sections[{index}]")
        known = set(self.ids) | {"contents", "summary", "scenes"}
        for anchor, at in self.anchors:
            if anchor not in known:
                raise ValueError(f"{at}: {anchor!r} is no section id of the page")

    def generated(self, value: Any, where: str) -> None:
        _string(value, where, nonempty=True)
        try:
            datetime.fromisoformat(value)
        except ValueError:
            raise ValueError(
                f"{where}: {value!r} is not an ISO 8601 time; use datetime.now(timezone.utc).isoformat()"
            ) from None

    def environment(self, value: Any, where: str) -> None:
        _mapping(value, where)
        for key, item in value.items():
            _string(key, f"{where} key {key!r}", nonempty=True)
            if not is_scalar(item):
                raise ValueError(
                    f"{where}.{key}: must be a str, number, bool or None, got {type(item).__name__}"
                )

    def reference_set(self, value: Any, where: str) -> None:
        _keys(
            value, where, required={"path", "manifest"}, optional={"manifest_sha256", "items", "description"}
        )
        _string(value["path"], f"{where}.path", nonempty=True)
        self.file(value["manifest"], f"{where}.manifest")
        if "manifest_sha256" in value:
            digest = value["manifest_sha256"]
            if not isinstance(digest, str) or not _SHA256.fullmatch(digest):
                raise ValueError(f"{where}.manifest_sha256: must be 64 lower-case hex digits, got {digest!r}")
        if "items" in value:
            _count(value["items"], f"{where}.items")
        if "description" in value:
            _string(value["description"], f"{where}.description")

    def metric_info(self, value: Any, where: str) -> None:
        _mapping(value, where)
        for name, info in value.items():
            _string(name, f"{where} key {name!r}", nonempty=True)
            _keys(info, f"{where}.{name}", required=set(), optional={"label", "better", "description"})
            for key in ("label", "description"):
                if key in info:
                    _string(info[key], f"{where}.{name}.{key}")
            if "better" in info and info["better"] not in _BETTER:
                raise ValueError(
                    f"{where}.{name}.better: must be 'lower' or 'higher', got {info['better']!r}"
                )

    def scene(self, scene: Any, where: str) -> None:
        _keys(
            scene,
            where,
            required={"name"},
            optional={"reference", "renders", "description", "heatmap_caption", "text", "figures", "tables",
                      "viewer"},
        )
        _string(scene["name"], f"{where}.name", nonempty=True)
        self.claim_id(scene_id(scene["name"]), f"{where}.name")
        for key in ("description", "heatmap_caption", "text"):
            if key in scene:
                _string(scene[key], f"{where}.{key}")
        if "reference" not in scene and scene.get("renders"):
            raise ValueError(f"{where}.renders: renders are shown beside the reference; add 'reference'")
        if "reference" in scene:
            reference = scene["reference"]
            _keys(reference, f"{where}.reference", required={"png"}, optional={"exr"})
            self.image(reference["png"], f"{where}.reference.png")
            if "exr" in reference:
                self.file(reference["exr"], f"{where}.reference.exr")
        labels: set[str] = set()
        renders = _list(scene.get("renders", []), f"{where}.renders")
        for index, render in enumerate(renders):
            self.render(render, f"{where}.renders[{index}]")
            if render["label"] in labels:
                raise ValueError(
                    f"{where}.renders[{index}].label: {render['label']!r} is used twice in this scene"
                )
            labels.add(render["label"])
        if "viewer" in scene:
            self.viewer(scene["viewer"], f"{where}.viewer")
        self.figures_and_tables(scene, where)

    def viewer(self, spec: Any, where: str) -> None:
        """A spec of :func:`harness.report.viewer.write_viewer_data`."""
        _keys(spec, where, required={"key", "data", "width", "height", "layers", "aovs", "masks", "errors",
                                     "rel_floor"}, optional=set())
        key = spec["key"]
        if not isinstance(key, str) or not _VIEWER_KEY.fullmatch(key):
            raise ValueError(f"{where}.key: must match {_VIEWER_KEY.pattern}, got {key!r}")
        if key in self.viewer_keys:
            raise ValueError(f"{where}.key: {key!r} is used by another viewer on the page")
        self.viewer_keys.add(key)
        self.file(spec["data"], f"{where}.data")
        for side in ("width", "height"):
            _count(spec[side], f"{where}.{side}")
            if spec[side] == 0:
                raise ValueError(f"{where}.{side}: must be positive")
        for name in ("layers", "aovs", "masks"):
            for index, item in enumerate(_list(spec[name], f"{where}.{name}")):
                _string(item, f"{where}.{name}[{index}]", nonempty=True)
        if not spec["layers"]:
            raise ValueError(f"{where}.layers: is empty; a viewer shows at least the reference")
        _mapping(spec["errors"], f"{where}.errors")
        for label, kinds in spec["errors"].items():
            if label not in spec["layers"]:
                raise ValueError(f"{where}.errors.{label}: names no layer of {spec['layers']}")
            for index, kind in enumerate(_list(kinds, f"{where}.errors.{label}")):
                _string(kind, f"{where}.errors.{label}[{index}]", nonempty=True)
        if not is_number(spec["rel_floor"]) or not spec["rel_floor"] > 0:
            raise ValueError(f"{where}.rel_floor: must be a positive number, got {spec['rel_floor']!r}")

    def render(self, render: Any, where: str) -> None:
        _keys(render, where, required={"label", "png"}, optional={"exr", "heatmap_png", "metrics"})
        _string(render["label"], f"{where}.label", nonempty=True)
        self.image(render["png"], f"{where}.png")
        if "exr" in render:
            self.file(render["exr"], f"{where}.exr")
        if "heatmap_png" in render:
            self.image(render["heatmap_png"], f"{where}.heatmap_png")
        if "metrics" in render:
            metrics = render["metrics"]
            _mapping(metrics, f"{where}.metrics")
            for mask, row in metrics.items():
                _string(mask, f"{where}.metrics key {mask!r}", nonempty=True)
                self.metric_row(row, f"{where}.metrics.{mask}")

    def metric_row(self, row: Any, where: str) -> None:
        _mapping(row, where)
        if "count" not in row:
            raise ValueError(f"{where}: missing key 'count' (the number of pixels in the mask)")
        _count(row["count"], f"{where}.count")
        for name, value in row.items():
            if isinstance(value, Mapping):
                for key, item in value.items():
                    if not is_scalar(item):
                        raise ValueError(f"{where}.{name}.{key}: must be a number, bool, str or None")
            elif not is_scalar(value):
                raise ValueError(f"{where}.{name}: must be a number, bool, str, None or a dict of those")

    def section(self, section: Any, where: str) -> None:
        _keys(section, where, required={"id", "title"}, optional={"text", "figures", "tables"})
        identifier = section["id"]
        if not isinstance(identifier, str) or not _SECTION_ID.fullmatch(identifier):
            raise ValueError(
                f"{where}.id: must match [a-z][a-z0-9_-]* (it is the page anchor), got {identifier!r}"
            )
        if identifier in RESERVED_IDS or identifier.startswith(SCENE_ID_PREFIX):
            raise ValueError(
                f"{where}.id: {identifier!r} is reserved for the report's own sections "
                f"({', '.join(sorted(RESERVED_IDS))}, {SCENE_ID_PREFIX}*); choose another id"
            )
        self.claim_id(identifier, f"{where}.id")
        _string(section["title"], f"{where}.title", nonempty=True)
        if "text" in section:
            _string(section["text"], f"{where}.text")
        self.figures_and_tables(section, where)

    def figures_and_tables(self, owner: Mapping[str, Any], where: str) -> None:
        for index, figure in enumerate(_list(owner.get("figures", []), f"{where}.figures")):
            _keys(figure, f"{where}.figures[{index}]", required={"png"}, optional={"caption", "alt"})
            self.image(figure["png"], f"{where}.figures[{index}].png")
            for key in ("caption", "alt"):
                if key in figure:
                    _string(figure[key], f"{where}.figures[{index}].{key}")
        for index, table in enumerate(_list(owner.get("tables", []), f"{where}.tables")):
            self.table(table, f"{where}.tables[{index}]")

    def table(self, table: Any, where: str) -> None:
        _keys(table, where, required={"columns", "rows"}, optional={"title", "caption", "links"})
        for key in ("title", "caption"):
            if key in table:
                _string(table[key], f"{where}.{key}")
        columns = _list(table["columns"], f"{where}.columns")
        if not columns:
            raise ValueError(f"{where}.columns: is empty; name at least one column")
        for index, column in enumerate(columns):
            _string(column, f"{where}.columns[{index}]", nonempty=True)
        for index, row in enumerate(_list(table["rows"], f"{where}.rows")):
            _list(row, f"{where}.rows[{index}]")
            if len(row) != len(columns):
                raise ValueError(
                    f"{where}.rows[{index}]: has {len(row)} cells, the table has {len(columns)} columns"
                )
            for cell_index, cell in enumerate(row):
                if not is_scalar(cell):
                    raise ValueError(
                        f"{where}.rows[{index}][{cell_index}]: must be a str, number, bool or None, "
                        f"got {type(cell).__name__}"
                    )
        if "links" in table:
            links = _list(table["links"], f"{where}.links")
            if len(links) != len(table["rows"]):
                raise ValueError(f"{where}.links: has {len(links)} entries, the table has {len(table['rows'])} rows")
            for index, anchor in enumerate(links):
                if anchor is not None:
                    _string(anchor, f"{where}.links[{index}]", nonempty=True)
                    self.anchors.append((anchor, f"{where}.links[{index}]"))

    def claim_id(self, identifier: str, where: str) -> None:
        if identifier in self.ids:
            raise ValueError(
                f"{where}: gives the section id {identifier!r}, already used by {self.ids[identifier]}"
            )
        self.ids[identifier] = where

    def file(self, value: Any, where: str) -> Path | None:
        _string(value, where, nonempty=True)
        parts = urlsplit(value)
        if parts.scheme or parts.netloc or value.startswith("/") or "\\" in value:
            raise ValueError(
                f"{where}: {value!r} must be a path relative to the report folder (no URL, no absolute path, "
                "'/' as separator): the report opens from disk and loads nothing from outside it"
            )
        if parts.query or parts.fragment:
            raise ValueError(f"{where}: {value!r} has a '?' or '#'; name the file only")
        if ".." in PurePosixPath(value).parts:
            raise ValueError(f"{where}: {value!r} leaves the report folder; copy the file into it")
        if self.out_dir is None:
            return None
        path = self.out_dir / value
        if not path.is_file():
            raise ValueError(
                f"{where}: {value!r} does not exist in {self.out_dir}; write it before the report"
            )
        return path

    def image(self, value: Any, where: str) -> None:
        path = self.file(value, where)
        if path is None:
            return
        try:
            with Image.open(path) as image:
                image.verify()
        except Exception as error:  # PIL raises many types for a corrupt or non-image file
            raise ValueError(f"{where}: {value!r} is not a readable PNG or JPEG image ({error})") from None


def _keys(value: Any, where: str, *, required: set[str], optional: set[str]) -> None:
    _mapping(value, where)
    missing = sorted(required - set(value))
    if missing:
        raise ValueError(f"{where}: missing key {missing[0]!r}")
    unknown = sorted(set(value) - required - optional)
    if unknown:
        known = ", ".join(sorted(required | optional))
        raise ValueError(f"{where}.{unknown[0]}: unknown key; the known keys are {known}")


def _mapping(value: Any, where: str) -> None:
    if not isinstance(value, Mapping):
        raise ValueError(f"{where}: must be a dict, got {type(value).__name__}")


def _list(value: Any, where: str) -> list[Any] | tuple[Any, ...]:
    if not isinstance(value, list | tuple):
        raise ValueError(f"{where}: must be a list, got {type(value).__name__}")
    return value


def _string(value: Any, where: str, *, nonempty: bool = False) -> None:
    if not isinstance(value, str):
        raise ValueError(f"{where}: must be a str, got {type(value).__name__}")
    if nonempty and not value.strip():
        raise ValueError(f"{where}: is empty")


def _count(value: Any, where: str) -> None:
    if not isinstance(value, numbers.Integral) or isinstance(value, bool | np.bool_) or value < 0:
        raise ValueError(f"{where}: must be a non-negative integer, got {value!r}")
