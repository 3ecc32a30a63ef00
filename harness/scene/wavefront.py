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
import warnings
from collections.abc import Iterator
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np

from harness.errors import HarnessWarning, SceneError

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

    def add(self, keyword: str, line: int, what: str, instead: str = "ignored") -> None:
        self.first.setdefault(keyword, line)
        self.count[keyword] = self.count.get(keyword, 0) + 1
        self.what[keyword] = what, instead

    def warn(self) -> None:
        for keyword, line in self.first.items():
            more = self.count[keyword] - 1
            also = f" (and {more} more line{'s' if more > 1 else ''})" if more else ""
            what, instead = self.what[keyword]
            warnings.warn(f"{self.file}:{line}: {keyword}: {what} is not supported; {instead}{also}",
                          HarnessWarning, stacklevel=4)


def _lines(path: Path) -> Iterator[tuple[int, str, list[str]]]:
    """(line number, keyword, arguments) of each statement, comments and blank lines skipped; a line ending in
    a backslash continues on the next."""
    text = path.read_text(encoding="utf-8").removeprefix("\ufeff")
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


def _statements(path: Path, kind: str) -> list[tuple[int, str, list[str]]]:
    """Every statement of the ``kind`` ("OBJ", "MTL") file ``path`` (:func:`_lines`), read before any is
    interpreted, so that an unreadable file is one located error."""
    try:
        return list(_lines(path))
    except (OSError, UnicodeDecodeError) as exc:
        raise SceneError(path, "", f"cannot read the {kind} file: {getattr(exc, 'strerror', None) or exc}") from None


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


def read_obj(path: Path) -> ObjMesh:
    """An OBJ file's faces (polygons split into fans of triangles), vertex normals and ``usemtl`` groups.

    Raises
    ------
    harness.errors.SceneError
        Naming the file and line, for a malformed statement or an index out of range.
    """
    path = Path(path)
    return _read_obj(path, *_stamp(path))


def _stamp(path: Path) -> tuple[int, int]:
    try:
        stat = path.stat()
    except OSError as exc:
        raise SceneError(path, "", f"cannot read the OBJ file: {exc.strerror}") from None
    return stat.st_mtime_ns, stat.st_size


@lru_cache(maxsize=16)
def _read_obj(path: Path, mtime_ns: int, size: int) -> ObjMesh:
    unsupported = _Unsupported(path)
    positions, normals = [], []
    corners: dict[tuple[int, int], int] = {}  # (position, normal or -1) -> vertex
    faces, face_group = [], []
    groups: dict[str | None, int] = {}
    group_lines: list[int] = []
    mtllibs = []
    group, group_line = None, 0
    for line, keyword, args in _statements(path, "OBJ"):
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
            polygon = []
            for corner in args:
                parts = corner.split("/")
                if len(parts) > 3:
                    raise SceneError(where, keyword, f"expected v, v/vt, v//vn or v/vt/vn, got {corner!r}")
                p = _index(where, parts[0], len(positions), "vertex")
                n = _index(where, parts[2], len(normals), "normal") if len(parts) == 3 and parts[2] else -1
                polygon.append(corners.setdefault((p, n), len(corners)))
            if group not in groups:
                groups[group] = len(groups)
                group_lines.append(group_line if group is not None else line)
            for k in range(1, len(polygon) - 1):  # a fan: the seed's polygons are convex
                faces.append((polygon[0], polygon[k], polygon[k + 1]))
                face_group.append(groups[group])
        elif keyword == "usemtl":
            if not args:
                raise SceneError(where, keyword, "names no material")
            group, group_line = " ".join(args), line
        elif keyword == "mtllib":
            if not args:
                raise SceneError(where, keyword, "names no file")
            # Several files, space-separated, as the format says; but a single name with spaces in it (`mtllib my
            # matérial.mtl`) is what a file beside the OBJ says it is.
            joined = " ".join(args)
            if len(args) > 1 and (path.parent / joined).is_file():
                args = [joined]
            mtllibs += [(path.parent / name, line) for name in args]
        elif keyword in _OBJ_HARMLESS:
            continue
        else:
            unsupported.add(keyword, line, _OBJ_UNSUPPORTED.get(keyword, "an unknown statement"))
    unsupported.warn()
    pairs = np.array(list(corners), dtype=np.int64).reshape(-1, 2)
    p = np.asarray(positions, dtype=np.float64).reshape(-1, 3)[pairs[:, 0]]
    table = np.vstack([np.asarray(normals, dtype=np.float64).reshape(-1, 3), np.full((1, 3), np.nan)])
    return ObjMesh(path, p, np.asarray(faces, dtype=np.int64).reshape(-1, 3), table[pairs[:, 1]],
                   np.asarray(face_group, dtype=np.int64), tuple(groups), tuple(group_lines), tuple(mtllibs))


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
