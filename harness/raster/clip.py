"""Vertex transform and clipping: world positions → clip space → the screen-space triangles to scan-convert.

1. :func:`transform_vertices`: ``p_world`` → ``p_clip`` with the camera's 4×4 matrix (float64).
2. :func:`clip_triangles`: Sutherland–Hodgman against the near and far planes and a guard band far
   outside the screen (the guard band only bounds ``p_screen`` so that huge coordinates stay finite; no
   visible sample lies beyond it). A clipped triangle becomes a fan of triangles whose vertices carry
   their barycentric coordinates in the original triangle (clip space is linear in world space, so these
   are the world-space-linear attributes of the new vertices). Zero-area and non-finite triangles go.

Watertightness: the near-plane intersection of a shared edge is computed from its lexicographically smaller
end point, so both triangles get the same new vertex; clipped vertices are put exactly on their plane, so end
points as large as 1e200 still clip correctly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from harness import kernel_cache, threads

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)

#: Guard band half-width in NDC units: clip |X|, |Y| <= GUARD·W. 2¹⁰ screens wide keeps |p_screen| below
#: ~10⁶ pixels, where float64 edge functions are still exact to ~10⁻¹⁰ px.
GUARD = 1024.0
#: The fewest vertices or faces per chunk of a parallel stage (:func:`harness.threads.run`).
_GRAIN = 2048
_MAX_POLY = 9  # a triangle clipped by 6 planes has at most 3 + 6 vertices
_POLY_FIELDS = 7  # X, Y, Z, W and the barycentric coordinates b0, b1, b2 in the original triangle
_BARY = 4  # the column of b0


@dataclass(frozen=True)
class RasterTriangles:
    """The triangles to scan-convert (R of them), after clipping, in screen space.

    Attributes
    ----------
    face : (R,) int64
        The original face each comes from.
    p_screen : (R, 3, 2) float64
        Vertex positions in pixels (x right, y down).
    inv_w : (R, 3) float64
        1/W = 1/z_camera per vertex.
    bary_index : (R,) int64
        −1 for an unclipped triangle (its vertices are the face's vertices 0, 1, 2), else the row of
        ``bary`` holding the barycentric coordinates (3 vertices × 3 weights) of its vertices in the face.
    bary : (C, 3, 3) float64
    """

    face: np.ndarray
    p_screen: np.ndarray
    inv_w: np.ndarray
    bary_index: np.ndarray
    bary: np.ndarray

    def __len__(self) -> int:
        return len(self.face)

    def arrays(self) -> tuple[np.ndarray, ...]:
        """(p_screen, inv_w, face, bary_index, bary): the fragment stage's kernels take them as one tuple."""
        return self.p_screen, self.inv_w, self.face, self.bary_index, self.bary


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _transform(p_world, m, out):
    # Serial: a few ns per vertex, less than waking the thread pool.
    for i in range(p_world.shape[0]):
        x, y, z = p_world[i, 0], p_world[i, 1], p_world[i, 2]
        for r in range(4):
            out[i, r] = m[r, 0] * x + m[r, 1] * y + m[r, 2] * z + m[r, 3]


def transform_vertices(p_world: np.ndarray, world_to_clip: np.ndarray) -> np.ndarray:
    """Clip coordinates (V, 4) float64 of world positions (V, 3) (huge inputs may give inf: dropped later)."""
    p_world = np.ascontiguousarray(p_world, dtype=np.float64)
    out = np.empty((len(p_world), 4))
    _transform(p_world, np.ascontiguousarray(world_to_clip, dtype=np.float64), out)
    return out


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _plane_distance(plane, v, i):
    """Signed distance-like value of clip-space vertex ``v[i]`` (X, Y, Z, W, …) to a clip plane; >= 0 inside.

    These helpers take an array and a row, not a row view: a view costs a reference count per call, and
    slices compile into loops of their own (seconds of a cold start).
    """
    if plane == 0:
        return v[i, 2]  # near: Z >= 0  <=>  z_camera >= near
    if plane == 1:
        return v[i, 3] - v[i, 2]  # far: Z <= W
    if plane == 2:
        return GUARD * v[i, 3] - v[i, 0]
    if plane == 3:
        return GUARD * v[i, 3] + v[i, 0]
    if plane == 4:
        return GUARD * v[i, 3] - v[i, 1]
    return GUARD * v[i, 3] + v[i, 1]


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _outcode(p_clip, i):
    """Bit k set: vertex i is outside clip plane k (as :func:`_plane_distance` orders them); 64: not finite."""
    x, y, z, w = p_clip[i, 0], p_clip[i, 1], p_clip[i, 2], p_clip[i, 3]
    if not abs(x) + abs(y) + abs(z) + abs(w) < np.inf:
        return 64
    code = 0
    if not z >= 0:
        code |= 1
    if not w - z >= 0:
        code |= 2
    if not GUARD * w - x >= 0:
        code |= 4
    if not GUARD * w + x >= 0:
        code |= 8
    if not GUARD * w - y >= 0:
        code |= 16
    if not GUARD * w + y >= 0:
        code |= 32
    return code


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _lex_less(v, i, j):
    """Whether vertex v[i] is lexicographically smaller than v[j] in (X, Y, Z, W)."""
    for q in range(4):
        if v[i, q] != v[j, q]:
            return v[i, q] < v[j, q]
    return False


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _snap_to_plane(plane, v, i):
    """Put a new vertex v[i] exactly on its clip plane: the coordinate the plane bounds is set, not interpolated,
    so that huge end points (|X| ~ 1e30) cannot leave it far off the plane by cancellation."""
    if plane == 0:
        v[i, 2] = 0.0
    elif plane == 1:
        v[i, 2] = v[i, 3]
    elif plane == 2:
        v[i, 0] = GUARD * v[i, 3]
    elif plane == 3:
        v[i, 0] = -GUARD * v[i, 3]
    elif plane == 4:
        v[i, 1] = GUARD * v[i, 3]
    else:
        v[i, 1] = -GUARD * v[i, 3]


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _clip_polygon(poly, scratch, n):
    """Clip the polygon ``poly[:n]`` against all planes; returns (vertex count, array holding the result)."""
    src, dst = poly, scratch
    for plane in range(6):
        m = 0
        for i in range(n):
            j = i + 1 if i + 1 < n else 0
            di = _plane_distance(plane, src, i)
            dj = _plane_distance(plane, src, j)
            if di >= 0:
                for q in range(_POLY_FIELDS):
                    dst[m, q] = src[i, q]
                m += 1
            if (di >= 0) != (dj >= 0):
                # From the lexicographically smaller end, so that a shared edge gives the same point.
                a, b, da, db = (i, j, di, dj) if _lex_less(src, i, j) else (j, i, dj, di)
                t = da / (da - db)
                for q in range(_POLY_FIELDS):
                    dst[m, q] = src[a, q] + t * (src[b, q] - src[a, q])
                _snap_to_plane(plane, dst, m)
                m += 1
        src, dst = dst, src
        n = m
        if n < 3:
            return 0, src
    return n, src


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _project(v, i, half_w, half_h):
    """Screen position and 1/W of row i of the clip-space vertex array v."""
    inv_w = 1.0 / v[i, 3]
    return half_w * (1.0 + v[i, 0] * inv_w), half_h * (1.0 - v[i, 1] * inv_w), inv_w


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def area2(x0, y0, x1, y1, x2, y2):
    """Twice the signed area of the triangle (x0, y0), (x1, y1), (x2, y2)."""
    return (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _usable(twice_area):
    return twice_area != 0.0 and abs(twice_area) < np.inf


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _emit(k, v, i0, i1, i2, half_w, half_h, xy, iw, write):
    """Project the triangle of rows i0, i1, i2 of the clip-space vertex array v; store it as raster
    triangle k when ``write``. Returns whether it has area."""
    x0, y0, iw0 = _project(v, i0, half_w, half_h)
    x1, y1, iw1 = _project(v, i1, half_w, half_h)
    x2, y2, iw2 = _project(v, i2, half_w, half_h)
    if not _usable(area2(x0, y0, x1, y1, x2, y2)):
        return False
    if write:
        xy[k, 0, 0], xy[k, 0, 1], iw[k, 0] = x0, y0, iw0
        xy[k, 1, 0], xy[k, 1, 1], iw[k, 1] = x1, y1, iw1
        xy[k, 2, 0], xy[k, 2, 1], iw[k, 2] = x2, y2, iw2
    return True


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _project_vertices(start, stop, p_clip, half_w, half_h, screen, codes):
    """Vertices start … stop − 1: screen position and 1/W (as :func:`_project` computes them) and outcode, so
    that a face inside every plane is projected by lookup, once per vertex instead of once per corner."""
    for i in range(start, stop):
        codes[i] = _outcode(p_clip, i)
        if codes[i] == 0:  # W >= near > 0; the others are only ever projected after clipping
            screen[i, 0], screen[i, 1], screen[i, 2] = _project(p_clip, i, half_w, half_h)


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _clip_face(f, p_clip, screen, codes, faces, half_w, half_h, poly, scratch, start, bary_start, xy, iw, bary,
               write):
    """Clip face ``f``; returns (raster triangle count, whether it was clipped).

    With ``write`` the triangles go to rows ``start…`` of ``xy`` and ``iw`` and, when clipped, their
    vertices' barycentric coordinates to rows ``bary_start…`` of ``bary``.
    """
    a, b, c = faces[f, 0], faces[f, 1], faces[f, 2]
    ca, cb, cc = codes[a], codes[b], codes[c]
    if (ca | cb | cc) & 64 or ca & cb & cc:
        return 0, False
    if (ca | cb | cc) == 0:
        x0, y0, x1, y1, x2, y2 = screen[a, 0], screen[a, 1], screen[b, 0], screen[b, 1], screen[c, 0], screen[c, 1]
        if not _usable(area2(x0, y0, x1, y1, x2, y2)):
            return 0, False
        if write:
            xy[start, 0, 0], xy[start, 0, 1], iw[start, 0] = x0, y0, screen[a, 2]
            xy[start, 1, 0], xy[start, 1, 1], iw[start, 1] = x1, y1, screen[b, 2]
            xy[start, 2, 0], xy[start, 2, 1], iw[start, 2] = x2, y2, screen[c, 2]
        return 1, False
    for k in range(3):
        for q in range(_BARY):
            poly[k, q] = p_clip[faces[f, k], q]
        for q in range(3):
            poly[k, _BARY + q] = 1.0 if q == k else 0.0
    n, res = _clip_polygon(poly, scratch, 3)
    count = 0
    for i in range(1, n - 1):  # a fan around vertex 0
        if not _emit(start + count, res, 0, i, i + 1, half_w, half_h, xy, iw, write):
            continue
        if write:
            for q in range(3):
                bary[bary_start + count, 0, q] = res[0, _BARY + q]
                bary[bary_start + count, 1, q] = res[i, _BARY + q]
                bary[bary_start + count, 2, q] = res[i + 1, _BARY + q]
        count += 1
    return count, True


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _clip_faces(start, stop, p_clip, screen, codes, faces, half_w, half_h, counts, clipped, offsets, bary_offsets,
                face_out, xy, iw, bary_index, bary, write, polygons):
    """Faces start … stop − 1 clipped: without ``write``, their raster triangle ``counts`` and whether each was
    ``clipped``; with it (``offsets`` and ``bary_offsets`` their running sums), their triangles. One kernel
    for both passes: one compilation. ``polygons``: two scratch polygons (:func:`_polygons`)."""
    poly, scratch = polygons
    for f in range(start, stop):
        first, bary_first = (offsets[f], bary_offsets[f]) if write else (0, 0)
        if write and offsets[f + 1] == first:
            continue
        # One call site: the face's clipping is inlined once, not once per pass.
        count, was_clipped = _clip_face(f, p_clip, screen, codes, faces, half_w, half_h, poly, scratch, first,
                                        bary_first, xy, iw, bary, write)
        if not write:
            counts[f], clipped[f] = count, was_clipped
            continue
        for k in range(first, first + count):
            face_out[k] = f
            bary_index[k] = bary_first + k - first if was_clipped else -1


def _polygons() -> tuple[np.ndarray, np.ndarray]:
    return np.empty((_MAX_POLY, _POLY_FIELDS)), np.empty((_MAX_POLY, _POLY_FIELDS))


def clip_triangles(p_clip: np.ndarray, faces: np.ndarray, width: int, height: int) -> RasterTriangles:
    """Clip every face against the near and far planes and the guard band, project to ``p_screen``.

    Faces wholly outside one plane, with a non-finite vertex, or of zero screen area are dropped.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    half_w, half_h = 0.5 * width, 0.5 * height
    screen = np.empty((len(p_clip), 3))
    codes = np.empty(len(p_clip), np.int64)
    threads.run(_project_vertices, len(p_clip), p_clip, half_w, half_h, screen, codes, grain=_GRAIN)
    counts = np.zeros(len(faces), np.int64)
    clipped = np.zeros(len(faces), np.bool_)
    offsets = np.zeros(len(faces) + 1, np.int64)
    bary_offsets = np.zeros(len(faces) + 1, np.int64)
    no_index, no_xy, no_iw, no_bary = np.empty(0, np.int64), np.empty((0, 3, 2)), np.empty((0, 3)), np.empty((0, 3, 3))
    threads.run(_clip_faces, len(faces), p_clip, screen, codes, faces, half_w, half_h, counts, clipped, offsets,
                bary_offsets, no_index, no_xy, no_iw, no_index, no_bary, False, grain=_GRAIN, scratch=_polygons)
    np.cumsum(counts, out=offsets[1:])
    np.cumsum(np.where(clipped, counts, 0), out=bary_offsets[1:])
    n_raster = int(offsets[-1])
    face_out = np.empty(n_raster, np.int64)
    xy = np.empty((n_raster, 3, 2))
    iw = np.empty((n_raster, 3))
    bary_index = np.empty(n_raster, np.int64)
    bary = np.empty((int(bary_offsets[-1]), 3, 3))
    threads.run(_clip_faces, len(faces), p_clip, screen, codes, faces, half_w, half_h, counts, clipped, offsets,
                bary_offsets, face_out, xy, iw, bary_index, bary, True, grain=_GRAIN, scratch=_polygons)
    return RasterTriangles(face_out, xy, iw, bary_index, bary)

