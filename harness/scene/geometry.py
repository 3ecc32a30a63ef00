"""Triangulation of the scene's shapes and the seed's vertex normals.

Every shape becomes a :class:`TriangleMesh` in world space. Smooth vertex normals are, as the seed's
Phong-shading recipe says, "the average unit normal vector at each polygon vertex": the normalised mean
of the unit normals of the faces sharing the vertex (after welding coincident vertices, so patch and
seam boundaries do not show). A mesh file's own vertex normals are used when it has them. With
``smooth = false`` every triangle gets its own three vertices carrying its face normal.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from harness.errors import SceneError
from harness.scene import model as m


@dataclass(frozen=True, eq=False)
class TriangleMesh:
    """Triangles in world space: positions ``p_world`` (V,3), ``faces`` (F,3) counter-clockwise seen from
    outside (right-hand rule gives the outward face normal), unit vertex normals ``n_world`` (V,3)."""

    p_world: np.ndarray
    faces: np.ndarray
    n_world: np.ndarray

    @property
    def face_normals(self) -> np.ndarray:
        """Unit geometric normals (F,3), zero for degenerate (zero-area) faces."""
        return unit_face_normals(self.p_world, self.faces)


def unit_face_normals(p: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = p[faces[:, 0]], p[faces[:, 1]], p[faces[:, 2]]
    cross = np.cross(b - a, c - a)
    length = np.linalg.norm(cross, axis=1, keepdims=True)
    # A face is degenerate when its area is negligible against its edge lengths (relative test, so that
    # meshes far from the origin or at any scale are judged alike).
    scale = np.maximum(np.linalg.norm(b - a, axis=1), np.linalg.norm(c - a, axis=1)) ** 2
    ok = length[:, 0] > 1e-12 * np.maximum(scale, np.finfo(float).tiny)
    out = np.zeros_like(cross)
    out[ok] = cross[ok] / length[ok]
    return out


def weld(p: np.ndarray, faces: np.ndarray, tol: float = 1e-9) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Merge vertices within ``tol`` × the mesh size of each other.

    Returns (welded positions, welded faces, index of each original vertex's welded vertex).
    """
    size = float(np.ptp(p, axis=0).max()) or 1.0
    keys = np.round(p / (tol * size)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    inverse = inverse.reshape(-1)
    return p[first], inverse[faces], inverse


#: Unit face normals that agree to this (rounded to a grid of this spacing) belong to one polygon. The
#: rounding of the vertex positions themselves tilts the two halves of a planar quad by ~1e-16·|p|/edge,
#: so a grid of 1e-9 split quads at random once a mesh sat ~1e4 units from the origin (vertex normals moved
#: by 2 %); at 1e-6 that takes |p|/edge ~ 1e10, and genuinely distinct faces differ by far more.
_SAME_PLANE = 1e-6


def average_unit_normals(p: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """The seed's vertex normals: normalised mean of the unit normals of the polygons around each vertex.

    Coincident vertices are welded first, so the result is continuous across seams. A vertex whose faces
    cancel or are all degenerate gets the zero vector (it can only belong to zero-area triangles or to a
    razor-thin fold, where no normal is meaningful).
    """
    welded_p, welded_faces, original_to_welded = weld(p, faces)
    fn = unit_face_normals(welded_p, welded_faces)
    # The seed's polygons, not their triangles: coplanar triangles around a vertex (a quad split in two)
    # are one polygon and count once, so the normal does not depend on how polygons were triangulated.
    corner_vertex = welded_faces.reshape(-1)
    corner_normal = np.repeat(fn, 3, axis=0)
    keys = np.column_stack([corner_vertex, np.round(corner_normal / _SAME_PLANE).astype(np.int64)])
    _, distinct = np.unique(keys, axis=0, return_index=True)
    acc = np.zeros_like(welded_p)
    np.add.at(acc, corner_vertex[distinct], corner_normal[distinct])
    length = np.linalg.norm(acc, axis=1, keepdims=True)
    normals = np.divide(acc, length, out=np.zeros_like(acc), where=length > 1e-12)
    return normals[original_to_welded]


def faceted(p: np.ndarray, faces: np.ndarray) -> TriangleMesh:
    """Unshared vertices, each carrying its face's normal (for ``smooth = false``)."""
    fn = unit_face_normals(p, faces)
    p_split = p[faces].reshape(-1, 3)
    return TriangleMesh(p_split, np.arange(len(p_split)).reshape(-1, 3), np.repeat(fn, 3, axis=0))


def _finish(p: np.ndarray, faces: np.ndarray, smooth: bool, normals: np.ndarray | None = None) -> TriangleMesh:
    """The mesh as the renderers take it. ``normals`` are the file's; a NaN row (a vertex the file gave no
    normal) gets the seed's average, as does every vertex when there are none."""
    p = np.ascontiguousarray(p, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    if not smooth:
        return faceted(p, faces)
    if normals is None or np.isnan(normals).any():
        average = average_unit_normals(p, faces)
        normals = average if normals is None else np.where(np.isnan(normals), average, normals)
    return TriangleMesh(p, faces, np.ascontiguousarray(normals, dtype=np.float64))


def _faces_of(mesh: TriangleMesh, keep: np.ndarray) -> TriangleMesh:
    """The triangles ``keep`` selects, with only the vertices they use."""
    faces = mesh.faces[keep]
    used, compact = np.unique(faces, return_inverse=True)
    return TriangleMesh(mesh.p_world[used], compact.reshape(faces.shape), mesh.n_world[used])


def _grid_faces(rows: int, cols: int) -> np.ndarray:
    """Two counter-clockwise triangles per cell of a (rows+1) × (cols+1) vertex grid (row-major)."""
    r, c = np.meshgrid(np.arange(rows), np.arange(cols), indexing="ij")
    v00 = (r * (cols + 1) + c).ravel()
    v01, v10 = v00 + 1, v00 + cols + 1
    v11 = v10 + 1
    return np.concatenate([np.stack([v00, v01, v11], 1), np.stack([v00, v11, v10], 1)])


def uv_sphere(center, radius: float, segments: int) -> tuple[np.ndarray, np.ndarray]:
    """A UV sphere: ``segments`` around the y axis, ``max(2, segments // 2)`` rings from pole to pole."""
    rings = max(2, segments // 2)
    theta = np.linspace(0.0, math.pi, rings + 1)  # polar angle from +y
    phi = np.linspace(0.0, 2 * math.pi, segments + 1)  # the seam vertices are welded by the normal step
    t, f = np.meshgrid(theta, phi, indexing="ij")
    dirs = np.stack([np.sin(t) * np.sin(f), np.cos(t), np.sin(t) * np.cos(f)], -1).reshape(-1, 3)
    faces = _grid_faces(rings, segments)
    p = np.asarray(center) + radius * dirs
    # Orientation: grid order (theta down, phi around) must give outward normals; fix it once if not.
    fn = unit_face_normals(p, faces)
    centroid_dir = p[faces].mean(axis=1) - np.asarray(center)
    if np.sum(np.einsum("ij,ij->i", fn, centroid_dir)) < 0:
        faces = faces[:, ::-1]
    keep = np.linalg.norm(unit_face_normals(p, faces), axis=1) > 0  # drop the pole's collapsed triangles
    return p, faces[keep]


def rectangle(obj: m.Rectangle, cells: int) -> tuple[np.ndarray, np.ndarray]:
    u, v, _ = obj.frame()
    s = np.linspace(-0.5, 0.5, cells + 1)
    a, b = np.meshgrid(s, s, indexing="ij")  # a along v (rows), b along u (columns)
    p = (np.asarray(obj.center) + (b.ravel()[:, None] * obj.size[0]) * u
         + (a.ravel()[:, None] * obj.size[1]) * v)
    return p, _grid_faces(cells, cells)  # counter-clockwise seen from +normal since u × v = normal


def _cylinder_rows(obj: m.Cylinder, segments: int) -> int:
    """Rows along the axis that keep the quads roughly square."""
    length = float(np.linalg.norm(np.subtract(obj.p1, obj.p0, dtype=np.float64)))
    return max(1, math.ceil(length / (2 * math.pi * obj.radius / segments)))


def cylinder(obj: m.Cylinder, segments: int) -> tuple[np.ndarray, np.ndarray]:
    p0, p1 = np.asarray(obj.p0, dtype=np.float64), np.asarray(obj.p1, dtype=np.float64)
    axis = p1 - p0
    length = float(np.linalg.norm(axis))
    w = axis / length
    u = np.cross(w, m._default_tangent(w))
    u /= np.linalg.norm(u)
    v = np.cross(w, u)
    rows = _cylinder_rows(obj, segments)
    h = np.linspace(0.0, 1.0, rows + 1)
    phi = np.linspace(0.0, 2 * math.pi, segments + 1)
    hh, ff = np.meshgrid(h, phi, indexing="ij")
    radial = np.cos(ff.ravel())[:, None] * u + np.sin(ff.ravel())[:, None] * v
    p = p0 + hh.ravel()[:, None] * axis + obj.radius * radial
    faces = _grid_faces(rows, segments)
    fn = unit_face_normals(p, faces)
    if np.sum(np.einsum("ij,ij->i", fn, radial[faces[:, 0]])) < 0:
        faces = faces[:, ::-1]
    return p, faces


def _apply(transform: m.Transform, p: np.ndarray, faces: np.ndarray, normals=None):
    mat = transform.matrix()
    p = p @ mat[:3, :3].T + mat[:3, 3]
    if np.linalg.det(mat[:3, :3]) < 0:  # a mirroring scale flips the winding
        faces = faces[:, ::-1]
    if normals is not None:
        normals = normals @ np.linalg.inv(mat[:3, :3])  # inverse transpose for normals
        normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return p, faces, normals


def triangle_count(obj: m.Object, tessellation: int | None = None) -> int | None:
    """How many triangles :func:`triangulate` makes of ``obj``, without making them; None for a mesh file
    (its count is in the file)."""
    t = tessellation if tessellation is not None else getattr(obj, "tessellation", 0)
    if isinstance(obj, m.Sphere):
        return 2 * t * (max(2, t // 2) - 1)  # the grid less the collapsed triangle of each cell at the poles
    if isinstance(obj, m.Rectangle):
        return 2 * t * t
    if isinstance(obj, m.Cylinder):
        return 2 * t * _cylinder_rows(obj, t)
    if isinstance(obj, m.Teapot):
        from harness.scene.teapot import teapot_triangle_count

        return teapot_triangle_count(t)
    return None


#: Mesh formats that are text only: a file of another kind reaches trimesh's encoding guesser, which needs a
#: module we do not install, and fails with "No module named 'charset_normalizer'".
_TEXT_MESH_FORMATS = (".obj", ".off")
_PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: The largest float32: Mitsuba and the rasterizer's float32 paths compute positions in it.
_FLOAT32_MAX = float(np.finfo(np.float32).max)


def _not_a_mesh(path) -> str | None:
    """What is wrong with a file that is plainly no mesh (an image, binary data in a text format), or None."""
    try:
        data = path.read_bytes()
    except OSError as exc:
        return f"cannot read it ({exc.strerror})"
    if data.startswith(_PNG_SIGNATURE):
        return "it is a PNG image, not a mesh"
    if path.suffix.lower() in _TEXT_MESH_FORMATS:
        try:
            data.decode("utf-8")
        except UnicodeDecodeError as exc:
            return (f"it is not a text {path.suffix[1:].upper()} file (byte {exc.start} is not UTF-8: binary "
                    f"data?)")
    return None


def load_mesh_file(file: Path, key: str, progress=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """Positions, faces and the file's own vertex normals (None when the file has none; a NaN row where an
    OBJ gave some corners a ``vn`` and not this one), of every face of the mesh file of the scene file's
    object ``key`` (``objects[2]``, for messages). A large OBJ reports its progress to ``progress``
    (:func:`harness.scene.wavefront.read_obj`)."""
    where = f"{key}.file"
    problem = _not_a_mesh(file)
    if problem:
        raise SceneError(file, "", f"cannot load mesh ({where}): {problem}")
    if file.suffix.lower() == ".obj":
        from harness.scene.wavefront import read_obj

        try:
            wavefront = read_obj(file, progress)
        except SceneError as exc:
            raise SceneError(exc.file, exc.key, f"{exc.message} ({where})") from None
        p, faces = wavefront.positions, wavefront.faces
        normals = wavefront.normals if wavefront.has_normals else None
    else:
        p, faces, normals = _trimesh_file(file, where)
    if len(faces) == 0 or len(p) == 0:
        raise SceneError(file, "", f"mesh has no triangles ({where})")
    if not np.isfinite(p).all():
        bad = int(np.flatnonzero(~np.isfinite(p).all(axis=1))[0])
        raise SceneError(file, "", f"vertex {bad} has a NaN or infinite coordinate ({where})")
    huge = np.abs(p) > _FLOAT32_MAX
    if huge.any():
        vertex, axis = (int(i) for i in np.argwhere(huge)[0])
        raise SceneError(file, "", f"vertex {vertex} has {'xyz'[axis]} = {p[vertex, axis]:g}, beyond the "
                         f"float32 range (±{_FLOAT32_MAX:.7g}) the renderers compute in ({where})")
    if normals is not None:
        length = np.linalg.norm(normals, axis=1)
        given = ~np.isnan(normals[:, 0])
        bad = np.flatnonzero(given & (~np.isfinite(length) | (length < 1e-12)))
        if len(bad):
            raise SceneError(file, "", f"vertex normal {int(bad[0])} is zero or not finite "
                             f"({len(bad)} such; {where}); fix the file or strip its normals")
        normals = normals / np.where(given, length, 1.0)[:, None]
    if not (unit_face_normals(p, faces) != 0).any():
        raise SceneError(file, "", f"every triangle is degenerate (zero area) ({where})")
    return p, faces, normals


def _trimesh_file(file: Path, where: str) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """A mesh file of a format other than OBJ, through trimesh: every triangle mesh it holds, each placed by
    the file's scene graph (glTF nodes), with the file's normals where every part has them."""
    import trimesh
    try:
        # Not force="mesh": that path drops the normals the file carries.
        loaded = trimesh.load(file, process=False)
    except ImportError:  # trimesh guessing the text encoding of a file it could not parse otherwise
        raise SceneError(file, "", f"cannot load mesh ({where}): it is neither a binary {file.suffix} "
                         "file nor UTF-8 text") from None
    except Exception as exc:  # trimesh raises many types for unreadable files
        raise SceneError(file, "", f"cannot load mesh ({where}): {exc}") from None
    if isinstance(loaded, trimesh.Scene):
        parts = []
        for node in loaded.graph.nodes_geometry:
            transform, name = loaded.graph[node]
            geometry = loaded.geometry[name]
            if isinstance(geometry, trimesh.Trimesh):
                parts.append((geometry, np.asarray(transform, dtype=np.float64)))
    else:
        parts = [(loaded, np.eye(4))] if isinstance(loaded, trimesh.Trimesh) else []
    if not parts:
        raise SceneError(file, "", f"file holds no triangle mesh ({where})")
    offsets = np.cumsum([0] + [len(g.vertices) for g, _ in parts])
    p = np.concatenate([np.asarray(g.vertices, dtype=np.float64) @ mat[:3, :3].T + mat[:3, 3] for g, mat in parts])
    faces = np.concatenate([np.asarray(g.faces, dtype=np.int64)[:, ::1 if np.linalg.det(mat[:3, :3]) > 0 else -1]
                            + o for (g, mat), o in zip(parts, offsets, strict=False)])
    # Only normals that came from the file sit in the cache before anyone asks trimesh to compute them.
    file_normals = [g._cache.cache.get("vertex_normals") for g, _ in parts]
    normals = None
    if all(n is not None for n in file_normals):
        normals = np.concatenate([np.asarray(n, dtype=np.float64) @ np.linalg.inv(mat[:3, :3])
                                  for n, (_, mat) in zip(file_normals, parts, strict=True)])
    return p, faces, normals


@lru_cache(maxsize=16)
def _mesh_file_cached(file: Path, stamp, transform: m.Transform, smooth: bool, key: str) -> TriangleMesh:
    """Every face of a mesh file, placed and with its normals: one per file (as of ``stamp``) for all its
    material groups."""
    p, faces, normals = load_mesh_file(file, key)
    p, faces, normals = _apply(transform, p, faces, normals)
    return _finish(p, faces, smooth, normals)


def _file_stamp(file: Path) -> tuple[int, int] | None:
    """When and how large: a mesh file edited since it was read is read again (None: unreadable, which the
    read itself reports)."""
    try:
        stat = file.stat()
    except OSError:
        return None
    return stat.st_mtime_ns, stat.st_size


@lru_cache(maxsize=64)
def _triangulate_cached(obj: m.Object, tessellation: int, stamp) -> TriangleMesh:
    if isinstance(obj, m.Sphere):
        p, faces = uv_sphere(obj.center, obj.radius, tessellation)
        return _finish(p, faces, obj.smooth)
    if isinstance(obj, m.Rectangle):
        p, faces = rectangle(obj, tessellation)
        return _finish(p, faces, obj.smooth)
    if isinstance(obj, m.Cylinder):
        p, faces = cylinder(obj, tessellation)
        return _finish(p, faces, obj.smooth)
    if isinstance(obj, m.Teapot):
        from harness.scene.teapot import teapot_mesh

        p, faces = teapot_mesh(tessellation)
        p, faces, _ = _apply(obj.transform, p, faces)
        return _finish(p, faces, obj.smooth)
    if isinstance(obj, m.Mesh):
        whole = _mesh_file_cached(obj.file, stamp, obj.transform, obj.smooth, obj.key)
        if obj.group is None:
            return whole
        from harness.scene.wavefront import read_obj

        wavefront = read_obj(obj.file)
        return _faces_of(whole, wavefront.face_group == wavefront.groups.index(obj.group))
    raise TypeError(f"cannot triangulate {type(obj).__name__}")


def triangulate(obj: m.Object, tessellation: int | None = None) -> TriangleMesh:
    """The object's triangle mesh in world space, at its own tessellation unless one is given."""
    if tessellation is None:
        tessellation = getattr(obj, "tessellation", 0)
    elif tessellation < 1:
        raise ValueError(f"tessellation: must be >= 1, got {tessellation}")
    return _triangulate_cached(obj, tessellation, _file_stamp(obj.file) if isinstance(obj, m.Mesh) else None)
