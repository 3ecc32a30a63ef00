"""Wavefront OBJ and MTL, read as the seed's model: faces grouped by ``usemtl``, materials with ``Ka``, ``Kd``,
``Ks`` (the reflection coefficients) and ``Ns`` (the exponent n), ``illum 1`` (ambient + diffuse) or
``illum 2`` (+ specular).

What the model has no place for (textures, transparency, refraction, emission, curves, smoothing groups, …)
is never dropped silently: each such statement is reported once, as a :class:`~harness.errors.HarnessWarning`
naming the file and the line where it first appears and how many more lines use it. What makes a file
unusable (a missing ``.mtl``, ``usemtl`` of a material no ``.mtl`` defines, a negative coefficient, a value
that is not a finite number, a face index out of range) is a :class:`~harness.errors.SceneError` naming the
file and line: ``model.mtl:7: Ns: must be >= 0, got -3``.
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from harness.errors import HarnessWarning, SceneError
from harness.progress import current
from harness.scene.polygons import PolygonError, triangulate

#: MTL statements outside the seed's model, and what each would have done. Textures share one entry.
_MTL_UNSUPPORTED = {
    "d": "transparency (dissolve)", "Tr": "transparency", "Tf": "a transmission filter",
    "Ni": "an index of refraction", "Ke": "emission", "sharpness": "reflection sharpness",
    "Pr": "PBR roughness", "Pm": "PBR metallic", "Ps": "PBR sheen", "Pc": "PBR clearcoat",
    "Pcr": "PBR clearcoat roughness", "aniso": "PBR anisotropy", "anisor": "PBR anisotropy rotation",
    "bump": "a bump map", "disp": "a displacement map", "decal": "a decal texture", "refl": "a reflection map",
    "norm": "a normal map",
}
#: OBJ statements the harness reads past without loss: texture coordinates, names of objects and groups.
_OBJ_HARMLESS = {"vt", "o", "g"}
#: OBJ statements outside a triangle mesh with per-vertex normals.
_OBJ_UNSUPPORTED = {
    "s": "smoothing groups (normals come from the file's vn, else the seed's average; smooth = false gives "
         "face normals)",
    "l": "line elements", "p": "point elements", "vp": "parameter-space vertices",
    "cstype": "free-form curves and surfaces", "curv": "free-form curves", "curv2": "free-form curves",
    "surf": "free-form surfaces", "deg": "free-form curves and surfaces", "bmat": "free-form curves and surfaces",
    "step": "free-form curves and surfaces", "parm": "free-form curves and surfaces", "trim": "trimming curves",
    "hole": "trimming curves", "scrv": "special curves", "sp": "special points", "end": "free-form curves",
    "con": "surface connectivity", "mg": "merging groups", "lod": "level of detail", "bevel": "bevel",
    "c_interp": "colour interpolation", "d_interp": "dissolve interpolation", "usemap": "texture maps",
    "maplib": "texture map libraries", "shadow_obj": "shadow objects", "trace_obj": "ray-tracing objects",
    "ctech": "curve approximation", "stech": "surface approximation",
}


@dataclass(frozen=True)
class MtlMaterial:
    """One ``newmtl`` block: the :class:`~harness.scene.model.Material` fields it gives (``ka``, ``kd``, ``ks``,
    ``n``; the others take the Material's defaults) and where it starts."""

    name: str
    file: Path
    line: int
    coefficients: dict = field(default_factory=dict)


@dataclass(frozen=True, eq=False)
class ObjMesh:
    """An OBJ's triangles: ``positions`` (V,3), ``faces`` (F,3), ``normals`` (V,3) with NaN rows where a corner
    gave no ``vn``; ``face_group`` (F,) indexes ``groups``, the ``usemtl`` names in order of first use (None for
    faces before any ``usemtl``); ``group_lines`` the line of each group's ``usemtl`` (of its first face for
    None); ``mtllibs`` the ``(path, line)`` of each ``mtllib``."""

    file: Path
    positions: np.ndarray
    faces: np.ndarray
    normals: np.ndarray
    face_group: np.ndarray
    groups: tuple[str | None, ...]
    group_lines: tuple[int, ...]
    mtllibs: tuple[tuple[Path, int], ...]

    @property
    def has_normals(self) -> bool:
        return bool(len(self.normals)) and not np.isnan(self.normals[:, 0]).all()


class _Unsupported:
    """Unsupported statements of one file: the first line of each, and how many lines in all."""

    def __init__(self, file: Path):
        self.file, self.first, self.count, self.what = file, {}, {}, {}

    def add(self, keyword: str, line: int, what: str, instead: str = "ignored", lines: int = 1) -> None:
        """``lines`` statements of ``keyword``, the first on ``line``."""
        self.first[keyword] = min(self.first.get(keyword, line), line)
        self.count[keyword] = self.count.get(keyword, 0) + lines
        self.what[keyword] = what, instead

    def warn(self) -> None:
        for keyword, line in sorted(self.first.items(), key=lambda item: item[1]):
            more = self.count[keyword] - 1
            also = f" (and {more} more line{'s' if more > 1 else ''})" if more else ""
            what, instead = self.what[keyword]
            warnings.warn(f"{self.file}:{line}: {keyword}: {what} is not supported; {instead}{also}",
                          HarnessWarning, stacklevel=4)


def _lines(text: str) -> Iterator[tuple[int, str, list[str]]]:
    """(line number, keyword, arguments) of each statement of ``text``, comments and blank lines skipped; a
    line ending in a backslash continues on the next."""
    pending, start = "", 0
    for number, raw in enumerate(text.splitlines(), 1):
        line = raw.split("#", 1)[0].rstrip()
        if not pending:
            start = number
        if line.endswith("\\"):
            pending += line[:-1] + " "
            continue
        words = (pending + line).split()
        pending = ""
        if words:
            yield start, words[0], words[1:]


def _text(path: Path, kind: str) -> str:
    """The text of the ``kind`` ("OBJ", "MTL") file ``path``, or a SceneError saying why it cannot be read."""
    try:
        return path.read_text(encoding="utf-8").removeprefix("\ufeff")
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(path, "", f"cannot read the {kind} file: {getattr(exc, 'strerror', None) or exc}") from None


def _statements(path: Path, kind: str) -> list[tuple[int, str, list[str]]]:
    """Every statement of the ``kind`` file ``path`` (:func:`_lines`), read before any is interpreted, so that
    an unreadable file is one located error."""
    return list(_lines(_text(path, kind)))


def _number(where: str, keyword: str, text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise SceneError(where, keyword, f"expected a number, got {text!r}") from None
    if not math.isfinite(value):
        raise SceneError(where, keyword, f"must be finite, got {text}")
    return value


def _numbers(where: str, keyword: str, args: list[str], least: int, most: int) -> list[float]:
    if not least <= len(args) <= most:
        count = str(least) if least == most else f"{least} to {most}"
        raise SceneError(where, keyword, f"expected {count} numbers, got {len(args)}: {' '.join(args)!r}")
    return [_number(where, keyword, a) for a in args]


def _rgb(where: str, keyword: str, args: list[str]) -> tuple[float, float, float]:
    if args and args[0] in ("spectral", "xyz"):
        raise SceneError(where, keyword, f"'{args[0]}' colours are not supported; give r g b")
    values = _numbers(where, keyword, args, 1, 3)
    if len(values) == 2:
        raise SceneError(where, keyword, f"expected r g b (or one number for grey), got {' '.join(args)!r}")
    rgb = tuple(values * 3) if len(values) == 1 else tuple(values)
    if min(rgb) < 0:
        raise SceneError(where, keyword, f"must be >= 0, got {' '.join(args)}")
    return rgb


def read_mtl(path: Path) -> dict[str, MtlMaterial]:
    """The materials of an MTL file, by name.

    ``illum 1`` drops ``Ks`` (the model without its specular term), ``illum 2`` or none keeps it; ``illum 0``
    and ``illum`` >= 3 are reported (constant colour, reflections and refraction are outside the model) and
    read as 1 and 2.

    Raises
    ------
    harness.errors.SceneError
        Naming the file and line, for a coefficient before any ``newmtl``, a negative or non-finite value, a
        duplicate material or a file that cannot be read.
    """
    unsupported = _Unsupported(path)
    blocks: dict[str, tuple[int, dict]] = {}
    illum: dict[str, int] = {}
    current = None
    for line, keyword, args in _statements(path, "MTL"):
        where = f"{path}:{line}"
        if keyword == "newmtl":
            if not args:
                raise SceneError(where, keyword, "names no material")
            current = " ".join(args)
            if current in blocks:
                raise SceneError(where, keyword, f"material {current!r} is defined twice (first on line "
                                 f"{blocks[current][0]})")
            blocks[current] = (line, {})
            continue
        known = keyword in ("Ka", "Kd", "Ks", "Ns", "illum")
        if keyword.startswith("map_") or keyword in _MTL_UNSUPPORTED or not known:
            what = ("a texture map" if keyword.startswith("map_") else
                    _MTL_UNSUPPORTED.get(keyword, "an unknown statement"))
            unsupported.add(keyword, line, what)
            continue
        if current is None:
            raise SceneError(where, keyword, "comes before any newmtl")
        coefficients = blocks[current][1]
        if keyword in ("Ka", "Kd", "Ks"):
            coefficients[keyword.lower()] = _rgb(where, keyword, args)
        elif keyword == "Ns":
            (n,) = _numbers(where, keyword, args, 1, 1)
            if n < 0:
                raise SceneError(where, keyword, f"must be >= 0, got {args[0]}")
            coefficients["n"] = n
        else:
            (value,) = _numbers(where, keyword, args, 1, 1)
            if value != int(value) or not 0 <= value <= 10:
                raise SceneError(where, keyword, f"must be an integer 0 to 10, got {args[0]}")
            if value == 0:
                unsupported.add("illum 0", line, "constant colour without lighting", "read as illum 1")
            elif value >= 3:
                unsupported.add(f"illum {int(value)}", line, "ray-traced reflection, refraction or shadows",
                                "read as illum 2")
            illum[current] = int(value)
    unsupported.warn()
    out = {}
    for name, (line, coefficients) in blocks.items():
        if illum.get(name, 2) <= 1:
            coefficients.pop("ks", None)
        out[name] = MtlMaterial(name, path, line, coefficients)
    return out


def _index(where: str, text: str, count: int, what: str) -> int:
    try:
        i = int(text)
    except ValueError:
        raise SceneError(where, "f", f"expected an integer {what} index, got {text!r}") from None
    resolved = i - 1 if i > 0 else count + i
    if i == 0 or not 0 <= resolved < count:
        raise SceneError(where, "f", f"{what} index {i} is out of range ({count} defined so far)")
    return resolved


#: OBJ files from this size on report their progress (to the ``progress`` of :func:`read_obj`): below it,
#: reading takes about a second or less.
PROGRESS_BYTES = 32 * 2**20
_CACHE: dict[tuple[Path, int, int], ObjMesh] = {}
_CACHE_SIZE = 16


def read_obj(path: Path, progress: Callable[[str], None] | None = None) -> ObjMesh:
    """An OBJ file's faces (polygons triangulated, :mod:`harness.scene.polygons`), vertex normals and ``usemtl``
    groups. A file of :data:`PROGRESS_BYTES` or more tells ``progress`` what it is doing, a line at a time
    (without one, the callback of :func:`harness.progress.reporting`).

    Raises
    ------
    harness.errors.SceneError
        Naming the file and line, for a malformed statement, an index out of range or a polygon that crosses
        itself.
    """
    path = Path(path)
    key = (path, *_stamp(path))
    if key not in _CACHE:
        if len(_CACHE) >= _CACHE_SIZE:
            del _CACHE[next(iter(_CACHE))]
        _CACHE[key] = _read_obj(path, (progress or current()) if key[2] >= PROGRESS_BYTES else None)
    return _CACHE[key]


def _stamp(path: Path) -> tuple[int, int]:
    try:
        stat = path.stat()
    except OSError as exc:
        raise SceneError(path, "", f"cannot read the OBJ file: {exc.strerror}") from None
    return stat.st_mtime_ns, stat.st_size


@dataclass(frozen=True, eq=False)
class _Polygons:
    """An OBJ's statements, read: ``positions`` (V, 3) and ``normals`` (N, 3) as the file lists them,
    ``pairs`` (U, 2) the (position, normal or -1) of each distinct corner in order of first use, ``corners``
    (C,) the corner of each polygon corner, polygon after polygon, of ``sizes`` (P,) corners from ``lines`` (P,)
    of the file, in the ``usemtl`` groups ``polygon_group`` (P,)."""

    positions: np.ndarray
    normals: np.ndarray
    pairs: np.ndarray
    corners: np.ndarray
    sizes: np.ndarray
    lines: np.ndarray
    polygon_group: np.ndarray
    groups: tuple[str | None, ...]
    group_lines: tuple[int, ...]
    mtllibs: tuple[tuple[Path, int], ...]


def _read_obj(path: Path, progress: Callable[[str], None] | None) -> ObjMesh:
    report = progress or (lambda message: None)
    report(f"{path.name}: reading {path.stat().st_size / 2**20:.0f} MiB")
    text = _text(path, "OBJ")
    unsupported = _Unsupported(path)
    try:
        polygons = _read_plain(path, text, unsupported, report)
    except (_Irregular, SceneError):  # the statement-by-statement reading decides, and finds the first error
        unsupported = _Unsupported(path)
        polygons = _read_statements(path, list(_lines(text)), unsupported)
    del text
    table = np.vstack([polygons.normals.reshape(-1, 3), np.full((1, 3), np.nan)])
    positions = polygons.positions.reshape(-1, 3)[polygons.pairs[:, 0]]
    report(f"{path.name}: {len(polygons.sizes)} faces read; cutting them into triangles")
    try:
        faces, polygon = triangulate(positions, polygons.corners, polygons.sizes)
    except PolygonError as exc:
        raise SceneError(f"{path}:{polygons.lines[exc.index]}", "f", exc.reason) from None
    unsupported.warn()
    return ObjMesh(path, positions, faces, table[polygons.pairs[:, 1]], polygons.polygon_group[polygon],
                   polygons.groups, polygons.group_lines, polygons.mtllibs)


def _read_statements(path: Path, statements: list[tuple[int, str, list[str]]],
                     unsupported: _Unsupported) -> _Polygons:
    """The OBJ's statements read one at a time, in order: the reading that names the first malformed line."""
    positions, normals = [], []
    pairs: dict[tuple[int, int], int] = {}  # (position, normal or -1) -> corner
    corners, sizes, lines, polygon_group = [], [], [], []
    groups: dict[str | None, int] = {}
    group_lines: list[int] = []
    mtllibs = []
    group, group_line = None, 0
    for line, keyword, args in statements:
        where = f"{path}:{line}"
        if keyword == "v":
            # x y z, optionally w (rational curves) or r g b (vertex colours, which the model has no place for)
            values = _numbers(where, keyword, args, 3, 6)
            if len(values) > 4:
                unsupported.add("v r g b", line, "vertex colours")
            positions.append(values[:3])
        elif keyword == "vn":
            normals.append(_numbers(where, keyword, args, 3, 3))
        elif keyword == "f":
            if len(args) < 3:
                raise SceneError(where, keyword, f"a face needs at least 3 vertices, got {len(args)}")
            for corner in args:
                parts = corner.split("/")
                if len(parts) > 3:
                    raise SceneError(where, keyword, f"expected v, v/vt, v//vn or v/vt/vn, got {corner!r}")
                p = _index(where, parts[0], len(positions), "vertex")
                n = _index(where, parts[2], len(normals), "normal") if len(parts) == 3 and parts[2] else -1
                corners.append(pairs.setdefault((p, n), len(pairs)))
            if group not in groups:
                groups[group] = len(groups)
                group_lines.append(group_line if group is not None else line)
            sizes.append(len(args))
            lines.append(line)
            polygon_group.append(groups[group])
        elif keyword == "usemtl":
            if not args:
                raise SceneError(where, keyword, "names no material")
            group, group_line = " ".join(args), line
        elif keyword == "mtllib":
            mtllibs += _mtllibs(path, line, args)
        elif keyword not in _OBJ_HARMLESS:
            unsupported.add(keyword, line, _OBJ_UNSUPPORTED.get(keyword, "an unknown statement"))
    return _Polygons(np.asarray(positions, dtype=np.float64), np.asarray(normals, dtype=np.float64),
                     np.array(list(pairs), dtype=np.int64).reshape(-1, 2), np.asarray(corners, dtype=np.int64),
                     np.asarray(sizes, dtype=np.int64), np.asarray(lines, dtype=np.int64),
                     np.asarray(polygon_group, dtype=np.int64), tuple(groups), tuple(group_lines), tuple(mtllibs))


def _mtllibs(path: Path, line: int, args: list[str]) -> list[tuple[Path, int]]:
    if not args:
        raise SceneError(f"{path}:{line}", "mtllib", "names no file")
    # Several files, space-separated, as the format says; but a single name with spaces in it (`mtllib my
    # matérial.mtl`) is what a file beside the OBJ says it is.
    joined = " ".join(args)
    if len(args) > 1 and (path.parent / joined).is_file():
        args = [joined]
    return [(path.parent / name, line) for name in args]


class _Irregular(Exception):
    """Something in an OBJ file that :func:`_read_plain` leaves to the statement-by-statement reading."""


#: Bytes of the numbers of ``v`` and ``vn`` lines, and of the corners of ``f`` lines, in the files that
#: :func:`_read_plain` reads (anything else, ``nan`` or ``0x1p3``, goes to the statement-by-statement reading).
_BLANK = b" \t\n"
_FLOAT_BYTES = np.zeros(256, dtype=bool)
_FLOAT_BYTES[list(b"0123456789.eE+-" + _BLANK)] = True
_CORNER_BYTES = np.zeros(256, dtype=bool)
_CORNER_BYTES[list(b"0123456789-/" + _BLANK)] = True
#: A comment, up to any of the line breaks that str.splitlines knows.
_COMMENT = re.compile("#[^\n\r\x0b\x0c\x1c\x1d\x1e\x85\u2028\u2029]*")
#: Longer digit strings than this may not fit an int64; the statement-by-statement reading says they are out of range.
_INDEX_DIGITS = 18


def _fields(text: str, allowed: np.ndarray, lines: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The bytes of ``text`` (``lines`` lines joined by newlines), the number of words on each line, and where
    each word starts; _Irregular when ``text`` holds bytes outside ``allowed``."""
    try:
        data = np.frombuffer(text.encode("ascii"), dtype=np.uint8)
    except UnicodeEncodeError:
        raise _Irregular from None
    if not allowed[data].all():
        raise _Irregular
    blank = (data == 32) | (data == 9) | (data == 10)
    starts = np.flatnonzero(~blank & np.concatenate([[True], blank[:-1]]))
    line = np.searchsorted(np.flatnonzero(data == 10), starts)
    return data, np.bincount(line, minlength=lines), starts


def _parse(text: str, dtype, count: int) -> np.ndarray:
    """The ``count`` numbers of the whitespace-separated ``text``; _Irregular unless there are exactly that many."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # NumPy warns where it stops early; the count says so too
        values = np.fromstring(text, dtype=dtype, sep=" ")
    if len(values) != count:
        raise _Irregular
    return values


def _plain_numbers(rests: list[str], least: int, most: int) -> tuple[np.ndarray, np.ndarray]:
    """The first three numbers of each of the ``rests`` of ``v`` or ``vn`` lines (least to most numbers, all
    finite), and how many each line had."""
    text = "\n".join(rests)
    _, counts, _ = _fields(text, _FLOAT_BYTES, len(rests))
    if len(rests) and not (least <= counts.min() and counts.max() <= most):
        raise _Irregular
    values = _parse(text, np.float64, int(counts.sum()))
    if not np.isfinite(values).all():
        raise _Irregular
    if (counts == 3).all():
        return values.reshape(-1, 3), counts
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]])
    return values[starts[:, None] + np.arange(3)], counts


def _plain_corners(rests: list[str]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The position and normal indices (as written, 0 where there is no ``vn``) of every corner of the ``f``
    lines' ``rests``, and the number of corners of each face; _Irregular unless
    every corner has the same form, v, v/vt, v//vn or v/vt/vn, with every index written."""
    text = "\n".join(rests).replace("//", "/0/")  # v//vn as v/0/vn: the same fields as v/vt/vn
    data, sizes, starts = _fields(text, _CORNER_BYTES, len(rests))
    if len(rests) and sizes.min() < 3:
        raise _Irregular
    slash = data == 47
    slashes = np.bincount(np.searchsorted(starts, np.flatnonzero(slash), side="right") - 1, minlength=len(starts))
    fields = int(slashes[0]) + 1 if len(slashes) else 1
    if fields > 3 or (slashes != fields - 1).any():
        raise _Irregular
    separator = slash | (data == 32) | (data == 9) | (data == 10)
    # An empty field (v/vt/, v/ vt) or a number too long for int64.
    after_separator = np.concatenate([[True], separator[:-1]])
    before_separator = np.concatenate([separator[1:], [True]])
    if (slash & (after_separator | before_separator)).any():
        raise _Irregular
    field_starts = np.flatnonzero(~separator & after_separator)
    field_ends = np.flatnonzero(~separator & before_separator)
    if (field_ends - field_starts).max(initial=0) >= _INDEX_DIGITS + 1:
        raise _Irregular
    values = _parse(text.replace("/", " "), np.int64, int(sizes.sum()) * fields).reshape(-1, fields)
    return values[:, 0], values[:, 2] if fields == 3 else np.zeros(len(values), dtype=np.int64), sizes


def _resolved(indices: np.ndarray, defined: np.ndarray) -> np.ndarray:
    """OBJ indices (1-based, or negative from the last of the ``defined`` so far) as 0-based; _Irregular for one
    out of range."""
    resolved = np.where(indices > 0, indices - 1, defined + indices)
    if ((indices == 0) | (resolved < 0) | (resolved >= defined)).any():
        raise _Irregular
    return resolved


def _read_plain(path: Path, text: str, unsupported: _Unsupported, report: Callable[[str], None]) -> _Polygons:
    """The OBJ's ``v``, ``vn`` and ``f`` statements read all at once, with NumPy, where the file is plain (no
    line continued, no index out of range, every number and corner well formed; else _Irregular): the same
    result as :func:`_read_statements`, many times faster on a large mesh."""
    if "\\" in text:
        raise _Irregular
    kinds: dict[str, tuple[list[int], list[str]]] = {"v": ([], []), "vn": ([], []), "f": ([], [])}
    others = []
    for number, line in enumerate(_COMMENT.sub("", text).splitlines(), 1):
        words = line.split(None, 1)
        if not words:
            continue
        kind = kinds.get(words[0])
        if kind is None:
            others.append((number, words[0], words[1].split() if len(words) > 1 else []))
        else:
            kind[0].append(number)
            kind[1].append(words[1] if len(words) > 1 else "")
    report(f"{path.name}: {len(kinds['v'][0])} vertices, {len(kinds['f'][0])} faces; parsing them")
    v_lines, vn_lines, f_lines = (np.asarray(kinds[k][0], dtype=np.int64) for k in ("v", "vn", "f"))
    positions, counts = _plain_numbers(kinds["v"][1], 3, 6)
    normals, _ = _plain_numbers(kinds["vn"][1], 3, 3)
    coloured = np.flatnonzero(counts > 4)
    if len(coloured):
        unsupported.add("v r g b", int(v_lines[coloured[0]]), "vertex colours", lines=len(coloured))
    position_index, normal_index, sizes = _plain_corners(kinds["f"][1])
    del kinds
    corner_lines = np.repeat(f_lines, sizes)
    p = _resolved(position_index, np.searchsorted(v_lines, corner_lines))
    has_normal = normal_index != 0
    n = np.full(len(p), -1, dtype=np.int64)
    n[has_normal] = _resolved(normal_index[has_normal], np.searchsorted(vn_lines, corner_lines[has_normal]))
    # Distinct (position, normal) corners in order of first use, as _read_statements numbers them.
    keys, first, corner = np.unique(p * (len(normals) + 1) + n + 1, return_index=True, return_inverse=True)
    order = np.argsort(first, kind="stable")
    rank = np.empty(len(order), dtype=np.int64)
    rank[order] = np.arange(len(order))
    keys = keys[order]
    pairs = np.stack([keys // (len(normals) + 1), keys % (len(normals) + 1) - 1], axis=1)

    materials, mtllibs = [], []
    for line, keyword, args in others:
        where = f"{path}:{line}"
        if keyword == "usemtl":
            if not args:
                raise SceneError(where, keyword, "names no material")
            materials.append((line, " ".join(args)))
        elif keyword == "mtllib":
            mtllibs += _mtllibs(path, line, args)
        elif keyword not in _OBJ_HARMLESS:
            unsupported.add(keyword, line, _OBJ_UNSUPPORTED.get(keyword, "an unknown statement"))
    # Each face's usemtl is the last before it; groups are numbered in order of first use by a face.
    names = list(dict.fromkeys(name for _, name in materials))
    statement_name = np.asarray([names.index(name) for _, name in materials] + [len(names)], dtype=np.int64)
    active = np.searchsorted(np.asarray([line for line, _ in materials], dtype=np.int64), f_lines) - 1
    key = statement_name[active]  # active -1 picks the last entry: no usemtl yet
    used, first_face, polygon_group = np.unique(key, return_index=True, return_inverse=True)
    order = np.argsort(first_face, kind="stable")
    group_number = np.empty(len(order), dtype=np.int64)
    group_number[order] = np.arange(len(order))
    groups = tuple(names[k] if k < len(names) else None for k in used[order])
    group_lines = tuple(int(materials[active[face]][0]) if active[face] >= 0 else int(f_lines[face])
                        for face in first_face[order])
    return _Polygons(positions, normals, pairs, rank[corner], sizes, f_lines, group_number[polygon_group.ravel()],
                     groups, group_lines, tuple(mtllibs))


def obj_materials(obj: ObjMesh, groups) -> dict[str, MtlMaterial]:
    """The material of each of the ``usemtl`` ``groups`` of ``obj`` (None: faces before any ``usemtl``), from
    its ``mtllib`` files (a later file's material of the same name wins, as in other readers). No file is read
    when ``groups`` is empty.

    Raises
    ------
    harness.errors.SceneError
        Naming the OBJ file and line, for faces before any ``usemtl``, a missing ``.mtl``, or a ``usemtl`` of
        a material no ``.mtl`` defines.
    """
    groups = list(groups)
    if not groups:
        return {}
    if None in groups:
        line = obj.group_lines[obj.groups.index(None)]
        raise SceneError(f"{obj.file}:{line}", "f", "a face before any usemtl has no material; add a usemtl, "
                         "or give the object a material in the scene")
    defined: dict[str, MtlMaterial] = {}
    for mtl, line in obj.mtllibs:
        if not mtl.is_file():
            raise SceneError(f"{obj.file}:{line}", "mtllib", f"{mtl.name} not found (looked for {mtl})")
        defined.update(read_mtl(mtl))
    out = {}
    for name in groups:
        line = obj.group_lines[obj.groups.index(name)]
        if name not in defined:
            libs = ", ".join(p.name for p, _ in obj.mtllibs) or "no mtllib"
            known = ", ".join(sorted(defined)) or "none"
            raise SceneError(f"{obj.file}:{line}", "usemtl", f"material {name!r} is not defined in {libs} "
                             f"(defined: {known})")
        out[name] = defined[name]
    return out
