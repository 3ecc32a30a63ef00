"""The rasterization pipeline: triangles in, shaded pixels out. It knows nothing about lighting.

Stages (each a numba kernel over all vertices, triangles, tiles or pixel rows; no Python loop per item;
parallel over chunks of triangles, tiles and rows):

1. :func:`transform_vertices`: ``p_world`` → ``p_clip`` with the camera's 4×4 matrix (float64).
2. :func:`clip_triangles`: Sutherland–Hodgman against the near and far planes and a guard band far
   outside the screen (the guard band only bounds ``p_screen`` so that huge coordinates stay finite; no
   visible sample lies beyond it). A clipped triangle becomes a fan of triangles whose vertices carry
   their barycentric coordinates in the original triangle (clip space is linear in world space, so these
   are the world-space-linear attributes of the new vertices). Zero-area and non-finite triangles go.
3. :func:`bin_triangles`: triangles listed per screen tile, in triangle order.
4. :func:`rasterize`: tiles in parallel; float64 edge functions with a top-left fill rule; a z-buffer on
   1/W (W = camera-space depth; larger 1/W is nearer; strict comparison, so of two triangles at exactly
   the same depth the one listed first wins). Back faces are rasterized like front faces. The result is a
   visibility buffer: the winning raster triangle per sample.
5. :func:`shade_pixels`: deferred shading: only the visible samples are shaded. For each, the
   barycentric weights in its original face (screen-space-linear or perspective-correct), its
   perspective-correct world position and the shader's interpolated varyings go to the fragment shader
   (:func:`harness.raster.shaders.fragment`, opaque to the pipeline); the results are box-filtered to
   pixels, and the per-pixel AOVs are taken from a representative sample. A colour-only frame of flat or
   Gouraud shading runs :func:`_shade_colours`, the same arithmetic without the AOVs and the model.

Watertightness: an edge function is always evaluated from the edge's lexicographically smaller end point
(x, then y) and negated as needed, so two triangles sharing an edge compute bit-identical values of
opposite sign at every sample; a sample exactly on the edge (value 0) belongs to the triangle for which
the edge is a top or left edge, of which there is exactly one. The near-plane intersection of a shared
edge is likewise computed from its lexicographically smaller end point, so both triangles get the same
new vertex; clipped vertices are put exactly on their plane, so end points as large as 1e200 still
clip correctly. Samples: the K × K ordered grid of :func:`harness.raster.camera.sample_offsets`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from harness.raster.shaders import FLAT, PHONG, ShaderProgram, bind, fragment
from harness.raster.shadows import STACK_DEPTH
from harness.vocabulary import RASTER_AOVS

#: Guard band half-width in NDC units: clip |X|, |Y| <= GUARD·W. 2¹⁰ screens wide keeps |p_screen| below
#: ~10⁶ pixels, where float64 edge functions are still exact to ~10⁻¹⁰ px.
GUARD = 1024.0
#: Tile side in samples: a tile's depth and id buffers (16 KiB) stay in L1/L2 cache.
TILE = 32
#: Faces per parallel chunk in the clipping stage (its scratch polygons are allocated once per chunk).
_CHUNK = 2048
#: Slack (in samples) of the per-row column ranges of :func:`_span`, which only skip samples that are
#: certainly outside; the crossing points it bounds are computed to ~1e-10 samples.
_SPAN_MARGIN = 1e-3
#: Triangles whose sample bounding box spans at least this many columns beyond the first have each row
#: narrowed to the columns between their edges' crossings (:func:`_span`); narrower ones test their few
#: samples directly (the crossings cost three divisions).
_NARROW_FROM = 4
_MAX_POLY = 9  # a triangle clipped by 6 planes has at most 3 + 6 vertices
_POLY_FIELDS = 7  # X, Y, Z, W and the barycentric coordinates b0, b1, b2 in the original triangle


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


@dataclass(frozen=True)
class Visibility:
    """The visibility buffer on the (height·K, width·K) sample grid.

    ``raster_id`` is the winning raster triangle per sample (−1: none); the depth test's 1/W values live
    in per-tile buffers only.
    ``fragment_count`` (only with ``count_fragments=True``) counts every triangle that covered the
    sample, before the depth test: 1 everywhere under a closed, non-overlapping surface.
    """

    raster_id: np.ndarray
    ssaa: int
    fragment_count: np.ndarray | None = None


@nb.njit(cache=True)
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


# ---------------------------------------------------------------------------------------------------------
# Clipping


@nb.njit(cache=True)
def _plane_distance(plane, v):
    """Signed distance-like value of clip-space vertex ``v`` (X, Y, Z, W, …) to a clip plane; >= 0 inside."""
    if plane == 0:
        return v[2]  # near: Z >= 0  <=>  z_camera >= near
    if plane == 1:
        return v[3] - v[2]  # far: Z <= W
    if plane == 2:
        return GUARD * v[3] - v[0]
    if plane == 3:
        return GUARD * v[3] + v[0]
    if plane == 4:
        return GUARD * v[3] - v[1]
    return GUARD * v[3] + v[1]


@nb.njit(cache=True, inline="always")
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


@nb.njit(cache=True)
def _lex_less(a, b):
    for q in range(4):
        if a[q] != b[q]:
            return a[q] < b[q]
    return False


@nb.njit(cache=True)
def _snap_to_plane(plane, v):
    """Put a new vertex exactly on its clip plane: the coordinate the plane bounds is set, not interpolated,
    so that huge end points (|X| ~ 1e30) cannot leave it far off the plane by cancellation."""
    if plane == 0:
        v[2] = 0.0
    elif plane == 1:
        v[2] = v[3]
    elif plane == 2:
        v[0] = GUARD * v[3]
    elif plane == 3:
        v[0] = -GUARD * v[3]
    elif plane == 4:
        v[1] = GUARD * v[3]
    else:
        v[1] = -GUARD * v[3]


@nb.njit(cache=True)
def _clip_polygon(poly, scratch, n):
    """Clip the polygon ``poly[:n]`` against all planes; returns (vertex count, array holding the result)."""
    src, dst = poly, scratch
    for plane in range(6):
        m = 0
        for i in range(n):
            j = i + 1 if i + 1 < n else 0
            di = _plane_distance(plane, src[i])
            dj = _plane_distance(plane, src[j])
            if di >= 0:
                dst[m, :] = src[i, :]
                m += 1
            if (di >= 0) != (dj >= 0):
                # From the lexicographically smaller end, so that a shared edge gives the same point.
                a, b, da, db = (i, j, di, dj) if _lex_less(src[i], src[j]) else (j, i, dj, di)
                t = da / (da - db)
                for q in range(_POLY_FIELDS):
                    dst[m, q] = src[a, q] + t * (src[b, q] - src[a, q])
                _snap_to_plane(plane, dst[m])
                m += 1
        src, dst = dst, src
        n = m
        if n < 3:
            return 0, src
    return n, src


@nb.njit(cache=True, inline="always")
def _project(v, i, half_w, half_h):
    """Screen position and 1/W of row i of the clip-space vertex array v."""
    inv_w = 1.0 / v[i, 3]
    return half_w * (1.0 + v[i, 0] * inv_w), half_h * (1.0 - v[i, 1] * inv_w), inv_w


@nb.njit(cache=True, inline="always")
def _area2(x0, y0, x1, y1, x2, y2):
    return (x1 - x0) * (y2 - y0) - (y1 - y0) * (x2 - x0)


@nb.njit(cache=True, inline="always")
def _usable(area2):
    return area2 != 0.0 and abs(area2) < np.inf


@nb.njit(cache=True, inline="always")
def _emit(k, v, i0, i1, i2, half_w, half_h, xy, iw, write):
    """Project the triangle of rows i0, i1, i2 of the clip-space vertex array v; store it as raster
    triangle k when ``write``. Returns whether it has area."""
    x0, y0, iw0 = _project(v, i0, half_w, half_h)
    x1, y1, iw1 = _project(v, i1, half_w, half_h)
    x2, y2, iw2 = _project(v, i2, half_w, half_h)
    if not _usable(_area2(x0, y0, x1, y1, x2, y2)):
        return False
    if write:
        xy[k, 0, 0], xy[k, 0, 1], iw[k, 0] = x0, y0, iw0
        xy[k, 1, 0], xy[k, 1, 1], iw[k, 1] = x1, y1, iw1
        xy[k, 2, 0], xy[k, 2, 1], iw[k, 2] = x2, y2, iw2
    return True


@nb.njit(cache=True, parallel=True)
def _project_vertices(p_clip, half_w, half_h, screen, codes):
    """Every vertex's screen position and 1/W (as :func:`_project` computes them) and its outcode: a face
    inside every plane is then projected by lookup, once per vertex instead of once per corner."""
    for i in nb.prange(p_clip.shape[0]):
        codes[i] = _outcode(p_clip, i)
        if codes[i] == 0:  # W >= near > 0; the others are only ever projected after clipping
            screen[i, 0], screen[i, 1], screen[i, 2] = _project(p_clip, i, half_w, half_h)


@nb.njit(cache=True, inline="always")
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
        if not _usable(_area2(x0, y0, x1, y1, x2, y2)):
            return 0, False
        if write:
            xy[start, 0, 0], xy[start, 0, 1], iw[start, 0] = x0, y0, screen[a, 2]
            xy[start, 1, 0], xy[start, 1, 1], iw[start, 1] = x1, y1, screen[b, 2]
            xy[start, 2, 0], xy[start, 2, 1], iw[start, 2] = x2, y2, screen[c, 2]
        return 1, False
    for k in range(3):
        poly[k, :4] = p_clip[faces[f, k]]
        poly[k, 4:] = 0.0
        poly[k, 4 + k] = 1.0
    n, res = _clip_polygon(poly, scratch, 3)
    count = 0
    for i in range(1, n - 1):  # a fan around vertex 0
        if not _emit(start + count, res, 0, i, i + 1, half_w, half_h, xy, iw, write):
            continue
        if write:
            for q in range(3):
                bary[bary_start + count, 0, q] = res[0, 4 + q]
                bary[bary_start + count, 1, q] = res[i, 4 + q]
                bary[bary_start + count, 2, q] = res[i + 1, 4 + q]
        count += 1
    return count, True


@nb.njit(cache=True, parallel=True)
def _clip_count(p_clip, screen, codes, faces, half_w, half_h):
    n_faces = faces.shape[0]
    counts = np.zeros(n_faces, np.int64)
    clipped = np.zeros(n_faces, np.bool_)
    for chunk in nb.prange((n_faces + _CHUNK - 1) // _CHUNK):
        poly = np.empty((_MAX_POLY, _POLY_FIELDS))
        scratch = np.empty((_MAX_POLY, _POLY_FIELDS))
        no_xy, no_iw, no_bary = np.empty((0, 3, 2)), np.empty((0, 3)), np.empty((0, 3, 3))
        for f in range(chunk * _CHUNK, min(n_faces, (chunk + 1) * _CHUNK)):
            counts[f], clipped[f] = _clip_face(f, p_clip, screen, codes, faces, half_w, half_h, poly, scratch, 0, 0,
                                               no_xy, no_iw, no_bary, False)
    return counts, clipped


@nb.njit(cache=True, parallel=True)
def _clip_fill(p_clip, screen, codes, faces, half_w, half_h, offsets, bary_offsets, clipped, face_out, xy, iw,
               bary_index, bary):
    n_faces = faces.shape[0]
    for chunk in nb.prange((n_faces + _CHUNK - 1) // _CHUNK):
        poly = np.empty((_MAX_POLY, _POLY_FIELDS))
        scratch = np.empty((_MAX_POLY, _POLY_FIELDS))
        for f in range(chunk * _CHUNK, min(n_faces, (chunk + 1) * _CHUNK)):
            start, stop = offsets[f], offsets[f + 1]
            if stop == start:
                continue
            _clip_face(f, p_clip, screen, codes, faces, half_w, half_h, poly, scratch, start, bary_offsets[f], xy, iw,
                       bary, True)
            for k in range(start, stop):
                face_out[k] = f
                bary_index[k] = bary_offsets[f] + k - start if clipped[f] else -1


def clip_triangles(p_clip: np.ndarray, faces: np.ndarray, width: int, height: int) -> RasterTriangles:
    """Clip every face against the near and far planes and the guard band, project to ``p_screen``.

    Faces wholly outside one plane, with a non-finite vertex, or of zero screen area are dropped.
    """
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    half_w, half_h = 0.5 * width, 0.5 * height
    screen = np.empty((len(p_clip), 3))
    codes = np.empty(len(p_clip), np.int64)
    _project_vertices(p_clip, half_w, half_h, screen, codes)
    counts, clipped = _clip_count(p_clip, screen, codes, faces, half_w, half_h)
    offsets = np.zeros(len(faces) + 1, np.int64)
    np.cumsum(counts, out=offsets[1:])
    bary_offsets = np.zeros(len(faces) + 1, np.int64)
    np.cumsum(np.where(clipped, counts, 0), out=bary_offsets[1:])
    n_raster = int(offsets[-1])
    face_out = np.empty(n_raster, np.int64)
    xy = np.empty((n_raster, 3, 2))
    iw = np.empty((n_raster, 3))
    bary_index = np.empty(n_raster, np.int64)
    bary = np.empty((int(bary_offsets[-1]), 3, 3))
    _clip_fill(p_clip, screen, codes, faces, half_w, half_h, offsets, bary_offsets, clipped, face_out, xy, iw,
               bary_index, bary)
    return RasterTriangles(face_out, xy, iw, bary_index, bary)


# ---------------------------------------------------------------------------------------------------------
# Triangle setup, shared by the rasterizer and the fragment stage


@nb.njit(cache=True)
def _edge(ax, ay, bx, by, orient):
    """Canonical form of the edge a→b of a triangle of orientation ``orient`` (±1, sign of its area).

    Returns (sx, sy, dx, dy, sign, top_left): the value at p is ``sign·(dx·(py − sy) − dy·(px − sx))``,
    positive inside, computed from the lexicographically smaller end point (sx, sy).
    """
    if ax < bx or (ax == bx and ay < by):
        sx, sy, dx, dy, sign = ax, ay, bx - ax, by - ay, orient
    else:
        sx, sy, dx, dy, sign = bx, by, ax - bx, ay - by, -orient
    # Direction with the inside on the left (y down): a top edge runs in +x, a left edge in −y.
    odx, ody = orient * (bx - ax), orient * (by - ay)
    top_left = ody < 0.0 or (ody == 0.0 and odx > 0.0)
    return sx, sy, dx, dy, sign, top_left


@nb.njit(cache=True)
def _inside(e, top_left):
    return e > 0.0 or (e == 0.0 and top_left)


@nb.njit(cache=True)
def _setup(xy, r):
    x0, y0 = xy[r, 0, 0], xy[r, 0, 1]
    x1, y1 = xy[r, 1, 0], xy[r, 1, 1]
    x2, y2 = xy[r, 2, 0], xy[r, 2, 1]
    orient = 1.0 if _area2(x0, y0, x1, y1, x2, y2) > 0.0 else -1.0
    e0 = _edge(x0, y0, x1, y1, orient)  # opposite vertex 2
    e1 = _edge(x1, y1, x2, y2, orient)  # opposite vertex 0
    e2 = _edge(x2, y2, x0, y0, orient)  # opposite vertex 1
    return e0, e1, e2


@nb.njit(cache=True)
def _edge_value(e, px, py):
    return e[4] * (e[2] * (py - e[1]) - e[3] * (px - e[0]))


# ---------------------------------------------------------------------------------------------------------
# Binning and scan conversion


#: Slack (in samples) of the sample bounding box of a triangle: only samples whose centre lies within its
#: vertices' bounds can be inside it, and those bounds (xmin·K − ½ …) are computed to ~1e-10 samples (|p_screen|
#: <= the guard band, ~1e6 px); the samples kept are still tested exactly.
_BBOX_MARGIN = 1e-7


@nb.njit(cache=True, inline="always")
def _sample_bbox(xy, r, ssaa, n_cols, n_rows):
    """Inclusive sample-index bounds (c0, c1, r0, r1) of the samples whose centres lie within raster
    triangle r's bounds (empty, c0 > c1 or r0 > r1, for a triangle between sample centres)."""
    xmin = min(xy[r, 0, 0], xy[r, 1, 0], xy[r, 2, 0])
    xmax = max(xy[r, 0, 0], xy[r, 1, 0], xy[r, 2, 0])
    ymin = min(xy[r, 0, 1], xy[r, 1, 1], xy[r, 2, 1])
    ymax = max(xy[r, 0, 1], xy[r, 1, 1], xy[r, 2, 1])
    # Sample s sits at (s + ½)/K; |p_screen| is bounded by the guard band, so the casts are safe.
    c0 = max(int(np.ceil(xmin * ssaa - 0.5 - _BBOX_MARGIN)), 0)
    c1 = min(int(np.floor(xmax * ssaa - 0.5 + _BBOX_MARGIN)), n_cols - 1)
    r0 = max(int(np.ceil(ymin * ssaa - 0.5 - _BBOX_MARGIN)), 0)
    r1 = min(int(np.floor(ymax * ssaa - 0.5 + _BBOX_MARGIN)), n_rows - 1)
    return c0, c1, r0, r1


@nb.njit(cache=True, parallel=True)
def _tile_ranges(xy, ssaa, n_cols, n_rows):
    """Tile column and row ranges (R, 4) of each raster triangle's samples; empty (1, 0, 1, 0) when it has none."""
    ranges = np.empty((xy.shape[0], 4), np.int64)
    for r in nb.prange(xy.shape[0]):
        c0, c1, r0, r1 = _sample_bbox(xy, r, ssaa, n_cols, n_rows)
        if c0 > c1 or r0 > r1:
            ranges[r, 0], ranges[r, 1], ranges[r, 2], ranges[r, 3] = 1, 0, 1, 0
        else:
            ranges[r, 0], ranges[r, 1], ranges[r, 2], ranges[r, 3] = c0 // TILE, c1 // TILE, r0 // TILE, r1 // TILE
    return ranges


@nb.njit(cache=True, parallel=True)
def _bin(ranges, tiles_x, tiles_y, bands):
    # Each band of tile rows is filled by one thread walking every triangle in order, so that the entries
    # stay in triangle order within each tile (the depth test breaks ties by it) and no two threads write
    # the same tile.
    n_tiles = tiles_x * tiles_y
    counts = np.zeros(n_tiles + 1, np.int64)
    band_rows = (tiles_y + bands - 1) // bands
    for band in nb.prange(bands):
        lo, hi = band * band_rows, min(tiles_y, (band + 1) * band_rows)
        for r in range(ranges.shape[0]):
            for ty in range(max(ranges[r, 2], lo), min(ranges[r, 3] + 1, hi)):
                for tx in range(ranges[r, 0], ranges[r, 1] + 1):
                    counts[ty * tiles_x + tx + 1] += 1
    offsets = np.cumsum(counts)
    fill = offsets[:-1].copy()
    entries = np.empty(offsets[-1], np.int64)
    for band in nb.prange(bands):
        lo, hi = band * band_rows, min(tiles_y, (band + 1) * band_rows)
        for r in range(ranges.shape[0]):
            for ty in range(max(ranges[r, 2], lo), min(ranges[r, 3] + 1, hi)):
                for tx in range(ranges[r, 0], ranges[r, 1] + 1):
                    t = ty * tiles_x + tx
                    entries[fill[t]] = r
                    fill[t] += 1
    return offsets, entries


def bin_triangles(raster: RasterTriangles, n_cols: int, n_rows: int, ssaa: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-tile lists of raster triangles: (offsets (T+1,), entries), tiles row-major, ``TILE`` samples wide."""
    tiles_x, tiles_y = -(-n_cols // TILE), -(-n_rows // TILE)
    ranges = _tile_ranges(raster.p_screen, ssaa, n_cols, n_rows)
    return _bin(ranges, tiles_x, tiles_y, min(nb.get_num_threads(), tiles_y))


@nb.njit(cache=True)
def _crossing(e, ssaa):
    """The edge's zero crossing on sample row ``row`` is at column coordinate A + B·row; returns (A, B).

    (B is NaN for an edge parallel to the rows.) Used only to narrow the columns tested per row.
    """
    sx, sy, dx, dy = e[0], e[1], e[2], e[3]
    if dy == 0.0:
        return 0.0, np.nan
    slope = dx / dy
    return ssaa * sx - 0.5 + slope * (0.5 - ssaa * sy), slope


@nb.njit(cache=True)
def _span(e, q, a, b, row, lo, hi):
    """Narrow the sample columns [lo, hi] of a row to those that may lie inside edge e.

    ``q`` is the row's part of the edge value, (a, b) from :func:`_crossing`. Only a speed-up: the
    columns kept are still tested exactly; conservative by ``_SPAN_MARGIN`` samples, far more than the
    rounding of the crossing point.
    """
    if np.isnan(b):  # parallel to the row: all inside or all outside
        return (lo, hi) if _inside(e[4] * q, e[5]) else (1, 0)
    bound = min(max(a + b * row, lo - 1.0), hi + 1.0)
    if e[4] * e[3] < 0.0:  # the value grows with x: the columns right of the crossing
        return max(lo, int(np.ceil(bound - _SPAN_MARGIN))), hi
    return lo, min(hi, int(np.floor(bound + _SPAN_MARGIN)))


@nb.njit(cache=True, parallel=True)
def _rasterize(xy, iw, offsets, entries, ssaa, n_cols, n_rows, raster_id, count, counting):
    tiles_x = (n_cols + TILE - 1) // TILE
    n_tiles = offsets.shape[0] - 1
    inv_k = 1.0 / ssaa
    for t in nb.prange(n_tiles):
        tc0, tr0 = (t % tiles_x) * TILE, (t // tiles_x) * TILE
        tc1, tr1 = min(tc0 + TILE, n_cols) - 1, min(tr0 + TILE, n_rows) - 1
        tile_id = np.full((TILE, TILE), -1, np.int32)
        tile_depth = np.zeros((TILE, TILE))  # 1/W; 0 is infinitely far
        for e in range(offsets[t], offsets[t + 1]):
            r = entries[e]
            c0, c1, r0, r1 = _sample_bbox(xy, r, ssaa, n_cols, n_rows)
            c0, c1, r0, r1 = max(c0, tc0), min(c1, tc1), max(r0, tr0), min(r1, tr1)
            if c0 > c1 or r0 > r1:
                continue
            e0, e1, e2 = _setup(xy, r)
            iw0, iw1, iw2 = iw[r, 0], iw[r, 1], iw[r, 2]
            # The three edge values sum to twice the area (non-zero: zero-area triangles were dropped).
            inv_area = 1.0 / abs(_area2(xy[r, 0, 0], xy[r, 0, 1], xy[r, 1, 0], xy[r, 1, 1], xy[r, 2, 0], xy[r, 2, 1]))
            # Narrowing each row to the edges' crossings pays only for triangles wider than a few samples.
            narrow = c1 - c0 >= _NARROW_FROM
            if narrow:
                a0, b0 = _crossing(e0, ssaa)
                a1, b1 = _crossing(e1, ssaa)
                a2, b2 = _crossing(e2, ssaa)
            for row in range(r0, r1 + 1):
                py = (row + 0.5) * inv_k
                # The row's part of each edge value, dx·(py − sy): the same bits for both owners of an edge.
                q0, q1, q2 = e0[2] * (py - e0[1]), e1[2] * (py - e1[1]), e2[2] * (py - e2[1])
                lo, hi = c0, c1
                if narrow:
                    lo, hi = _span(e0, q0, a0, b0, row, lo, hi)
                    lo, hi = _span(e1, q1, a1, b1, row, lo, hi)
                    lo, hi = _span(e2, q2, a2, b2, row, lo, hi)
                for col in range(lo, hi + 1):
                    px = (col + 0.5) * inv_k
                    v0 = e0[4] * (q0 - e0[3] * (px - e0[0]))
                    if not _inside(v0, e0[5]):
                        continue
                    v1 = e1[4] * (q1 - e1[3] * (px - e1[0]))
                    if not _inside(v1, e1[5]):
                        continue
                    v2 = e2[4] * (q2 - e2[3] * (px - e2[0]))
                    if not _inside(v2, e2[5]):
                        continue
                    if counting:
                        count[row, col] += 1
                    inv_w = (v1 * iw0 + v2 * iw1 + v0 * iw2) * inv_area
                    if inv_w > tile_depth[row - tr0, col - tc0]:
                        tile_depth[row - tr0, col - tc0] = inv_w
                        tile_id[row - tr0, col - tc0] = r
        for row in range(tr0, tr1 + 1):
            for col in range(tc0, tc1 + 1):
                raster_id[row, col] = tile_id[row - tr0, col - tc0]


def rasterize(raster: RasterTriangles, width: int, height: int, ssaa: int = 1, *,
              count_fragments: bool = False) -> Visibility:
    """Scan-convert ``raster`` on the (height·K, width·K) sample grid with a z-buffer: the visibility buffer.

    With ``count_fragments`` the result also counts, per sample, the triangles that covered it (a
    debugging and testing aid for the fill rule).
    """
    n_cols, n_rows = width * ssaa, height * ssaa
    offsets, entries = bin_triangles(raster, n_cols, n_rows, ssaa)
    raster_id = np.empty((n_rows, n_cols), np.int32)
    count = np.zeros((n_rows, n_cols) if count_fragments else (1, 1), np.int32)
    _rasterize(raster.p_screen, raster.inv_w, offsets, entries, ssaa, n_cols, n_rows, raster_id, count,
               count_fragments)
    return Visibility(raster_id, ssaa, count if count_fragments else None)


@nb.njit(cache=True, parallel=True)
def _mark_visible(raster_id, face_of, faces, face_seen, vertex_seen):
    for row in nb.prange(raster_id.shape[0]):
        last = -1
        for col in range(raster_id.shape[1]):
            r = raster_id[row, col]
            if r >= 0 and r != last:  # a triangle covers runs of samples: mark it once per run
                last = r
                f = face_of[r]
                face_seen[f] = True  # threads may write the same True: no race on the value
                vertex_seen[faces[f, 0]] = True
                vertex_seen[faces[f, 1]] = True
                vertex_seen[faces[f, 2]] = True


def visible(visibility: Visibility, raster: RasterTriangles, faces: np.ndarray,
            n_vertices: int) -> tuple[np.ndarray, np.ndarray]:
    """Which faces (F,) and vertices (V,) some sample sees: the only ones whose shading a frame reads."""
    face_seen = np.zeros(len(faces), np.bool_)
    vertex_seen = np.zeros(n_vertices, np.bool_)
    if len(raster):
        _mark_visible(visibility.raster_id, raster.face, np.ascontiguousarray(faces, dtype=np.int64), face_seen,
                      vertex_seen)
    return face_seen, vertex_seen


# ---------------------------------------------------------------------------------------------------------
# Deferred shading and resolve


def centre_order(ssaa: int) -> np.ndarray:
    """Local sample indices of a pixel sorted by distance to the pixel centre (ties: row-major order)."""
    offsets = np.arange(ssaa) + 0.5 - ssaa / 2
    y, x = np.meshgrid(offsets, offsets, indexing="ij")
    return np.argsort((x * x + y * y).ravel(), kind="stable").astype(np.int64)


@nb.njit(cache=True, inline="always")
def _representative(labels, order):
    """Local sample standing for the pixel in the AOVs, −1 for background (see :func:`shade_pixels`)."""
    best, best_count = 0, 0
    for a in range(order.shape[0]):
        la = labels[order[a]]
        n_same = 0
        for s in range(labels.shape[0]):
            if labels[s] == la:
                n_same += 1
        if n_same > best_count:  # strict: a tie goes to the label met first, nearer the centre
            best, best_count = order[a], n_same
    return best if labels[best] > 0 else -1


@nb.njit(cache=True, inline="always")
def _face_weights(e0, e1, e2, sx, sy, iw, r, bary_index, bary, perspective, need_perspective):
    """Barycentric weights of sample (sx, sy) in the original face of raster triangle r (edges e0, e1, e2):
    (w0, w1, w2) to interpolate the varyings with (perspective-correct with ``perspective``, else linear in
    screen space), (p0, p1, p2) perspective-correct and the depth z = W, the latter two only with
    ``need_perspective`` (else the screen-space weights and 0; ``perspective`` implies it)."""
    v0, v1, v2 = _edge_value(e0, sx, sy), _edge_value(e1, sx, sy), _edge_value(e2, sx, sy)
    inv_total = 1.0 / (v0 + v1 + v2)
    s0, s1, s2 = v1 * inv_total, v2 * inv_total, v0 * inv_total
    p0, p1, p2, z = s0, s1, s2, 0.0
    if need_perspective:
        h0, h1, h2 = s0 * iw[r, 0], s1 * iw[r, 1], s2 * iw[r, 2]
        z = 1.0 / (h0 + h1 + h2)
        p0, p1, p2 = h0 * z, h1 * z, h2 * z
    b = bary_index[r]
    if b >= 0:  # a clipped piece: to barycentrics in the original face
        t0 = s0 * bary[b, 0, 0] + s1 * bary[b, 1, 0] + s2 * bary[b, 2, 0]
        t1 = s0 * bary[b, 0, 1] + s1 * bary[b, 1, 1] + s2 * bary[b, 2, 1]
        t2 = s0 * bary[b, 0, 2] + s1 * bary[b, 1, 2] + s2 * bary[b, 2, 2]
        if need_perspective:
            u0 = p0 * bary[b, 0, 0] + p1 * bary[b, 1, 0] + p2 * bary[b, 2, 0]
            u1 = p0 * bary[b, 0, 1] + p1 * bary[b, 1, 1] + p2 * bary[b, 2, 1]
            u2 = p0 * bary[b, 0, 2] + p1 * bary[b, 1, 2] + p2 * bary[b, 2, 2]
            p0, p1, p2 = u0, u1, u2
        else:
            p0, p1, p2 = t0, t1, t2
        s0, s1, s2 = t0, t1, t2
    if perspective:
        return p0, p1, p2, p0, p1, p2, z
    return s0, s1, s2, p0, p1, p2, z


@nb.njit(cache=True, inline="always")
def _interpolate_into(out, weights, vertex_vary, a, b, c, n):
    """out[:n] = the first n vertex varyings of vertices a, b, c, weighted in the varyings' dtype."""
    for q in range(n):
        out[q] = weights[0] * vertex_vary[a, q] + weights[1] * vertex_vary[b, q] + weights[2] * vertex_vary[c, q]


@nb.njit(cache=True, parallel=True)
def _shade_colours(raster_id, xy, iw, face_of, bary_index, bary, faces, vertex_vary, face_vary, ssaa, perspective,
                   shader, rgb):
    """The colour alone, for the shaders whose fragment stage is a lookup (flat) or an interpolation of one
    colour (Gouraud): :func:`_shade_pixels` without the AOVs, the model and their bookkeeping, whose code
    (compiled in, if never run) costs that kernel registers at every sample. The same operations in the same
    order, so the same bits."""
    height, width = rgb.shape[0], rgb.shape[1]
    inv_k = 1.0 / ssaa
    inv_kk = 1.0 / (ssaa * ssaa)
    for prow in nb.prange(height):
        weights = np.empty(3, vertex_vary.dtype)  # rounded to the varyings' dtype, as _shade_pixels rounds them
        acc = np.empty(3, vertex_vary.dtype)
        out = np.empty(3, vertex_vary.dtype)
        last = -1
        e0, e1, e2 = _setup(xy, 0)
        for px in range(width):
            first = True
            for srow in range(prow * ssaa, prow * ssaa + ssaa):
                for scol in range(px * ssaa, px * ssaa + ssaa):
                    r = raster_id[srow, scol]
                    if r < 0:
                        continue
                    f = face_of[r]
                    if shader == FLAT:
                        for q in range(3):
                            out[q] = face_vary[f, q]
                    else:
                        if r != last:
                            e0, e1, e2 = _setup(xy, r)
                            last = r
                        weights[0], weights[1], weights[2], _, _, _, _ = _face_weights(
                            e0, e1, e2, (scol + 0.5) * inv_k, (srow + 0.5) * inv_k, iw, r, bary_index, bary,
                            perspective, perspective)
                        _interpolate_into(out, weights, vertex_vary, faces[f, 0], faces[f, 1], faces[f, 2], 3)
                    if ssaa == 1:
                        for q in range(3):
                            acc[q] = out[q]
                    else:
                        if first:
                            for q in range(3):
                                acc[q] = 0.0
                        for q in range(3):
                            acc[q] += out[q]
                    first = False
            if not first:
                for q in range(3):
                    rgb[prow, px, q] = acc[q] * inv_kk


@nb.njit(cache=True, parallel=True)
def _shade_pixels(raster_id, xy, iw, face_of, bary_index, bary, faces, p_world, face_object, vertex_vary,
                  face_vary, ssaa, perspective, order, shader, uniforms, wants, rgb, ambient, diffuse, specular, depth,
                  position, normal, object_id, coverage):
    height, width = rgb.shape[0], rgb.shape[1]
    kk = ssaa * ssaa
    inv_k = 1.0 / ssaa
    inv_kk = 1.0 / kk
    n_vary = vertex_vary.shape[1]
    w_terms, w_normal, w_depth, w_position, w_object, w_coverage = wants[0], wants[1], wants[2], wants[3], \
        wants[4], wants[5]
    # The representative sample matters only to the AOVs it gives; flat shading needs no weights at all
    # unless an AOV is interpolated, Gouraud and Phong need no position unless shaded there or asked for.
    w_sample = w_normal or w_depth or w_position or w_object
    need_weights = shader != FLAT or w_depth or w_position
    need_position = shader == PHONG or w_position
    # Perspective-correct weights (and the depth, a by-product) only where they are read.
    need_perspective = perspective or need_position or w_depth
    n_out = 12 if (w_terms or shader == PHONG) else 3
    for prow in nb.prange(height):
        weights = np.empty(3, vertex_vary.dtype)
        vary = np.empty(n_vary, vertex_vary.dtype)
        p = np.zeros(3, vertex_vary.dtype)
        out = np.empty(12, vertex_vary.dtype)
        nrm = np.empty(3, vertex_vary.dtype)
        acc = np.empty(12, vertex_vary.dtype)
        labels = np.empty(kk, np.int64)
        stack = np.empty(STACK_DEPTH, np.int64)
        g0, g1, g2, g3, g4, g5, g6 = bind(uniforms)  # the shader's uniforms, unpacked once per thread
        last = -1
        e0, e1, e2 = _setup(xy, 0)
        for px in range(width):
            rep = 0
            if kk > 1:
                covered = 0
                s = 0
                for srow in range(prow * ssaa, prow * ssaa + ssaa):
                    for scol in range(px * ssaa, px * ssaa + ssaa):
                        r = raster_id[srow, scol]
                        labels[s] = face_object[face_of[r]] + 1 if r >= 0 else 0
                        covered += r >= 0
                        s += 1
                if covered == 0:
                    continue  # the outputs are zero-initialised: background pages are never touched
                if w_sample:
                    rep = _representative(labels, order)
            elif raster_id[prow, px] < 0:
                continue
            for q in range(n_out):  # a loop, not a slice: a slice is a view, reference-counted
                acc[q] = 0.0
            covered = 0
            s = -1
            # Sample rows and columns, not s // K and s % K: an integer division costs tens of cycles.
            for srow in range(prow * ssaa, prow * ssaa + ssaa):
                for scol in range(px * ssaa, px * ssaa + ssaa):
                    s += 1
                    r = raster_id[srow, scol]
                    if r < 0:
                        continue
                    covered += 1
                    f = face_of[r]
                    z = 0.0
                    if need_weights:
                        if r != last:
                            e0, e1, e2 = _setup(xy, r)
                            last = r
                        sx, sy = (scol + 0.5) * inv_k, (srow + 0.5) * inv_k
                        weights[0], weights[1], weights[2], p0, p1, p2, z = _face_weights(
                            e0, e1, e2, sx, sy, iw, r, bary_index, bary, perspective, need_perspective)
                        a, bb, c = faces[f, 0], faces[f, 1], faces[f, 2]
                        if need_position:
                            for q in range(3):
                                p[q] = p0 * p_world[a, q] + p1 * p_world[bb, q] + p2 * p_world[c, q]
                        _interpolate_into(vary, weights, vertex_vary, a, bb, c, n_vary)
                    fragment(shader, vary, face_vary, f, p, face_object[f], g0, g1, g2, g3, g4, g5, g6, stack, out, nrm,
                             w_terms, w_normal)
                    if kk == 1:
                        for q in range(n_out):
                            acc[q] = out[q]
                    else:
                        for q in range(n_out):
                            acc[q] += out[q]
                    if s == rep and w_sample:
                        if w_depth:
                            depth[prow, px] = z
                        if w_object:
                            object_id[prow, px] = face_object[f] + 1
                        if w_position:
                            for q in range(3):
                                position[prow, px, q] = p[q]
                        if w_normal:
                            for q in range(3):
                                normal[prow, px, q] = nrm[q]
            for q in range(3):
                rgb[prow, px, q] = acc[q] * inv_kk
            if w_terms:
                for q in range(3):
                    ambient[prow, px, q] = acc[3 + q] * inv_kk
                    diffuse[prow, px, q] = acc[6 + q] * inv_kk
                    specular[prow, px, q] = acc[9 + q] * inv_kk
            if w_coverage:
                coverage[prow, px] = covered * inv_kk


def shade_pixels(visibility: Visibility, raster: RasterTriangles, faces: np.ndarray, p_world: np.ndarray,
                 face_object: np.ndarray, program: ShaderProgram, *, interp: str = "screen",
                 aovs=RASTER_AOVS) -> dict[str, np.ndarray]:
    """Deferred shading of every visible sample, box-filtered to pixels, with the per-pixel AOVs ``aovs``.

    Per covered sample: barycentric weights in its original face (float64; "screen": linear in screen
    space, "perspective": perspective-correct), the perspective-correct world position, the shader's
    vertex varyings interpolated with those weights (in the varyings' dtype) and its face varyings; the
    shader (:func:`harness.raster.shaders.fragment`) returns the colour, the ambient, diffuse and specular
    terms and the shading normal. They are averaged over the K × K samples (uncovered ones count as 0). What
    no output needs is not computed: the terms only for their AOVs, the weights of flat shading only for
    ``depth`` and ``position``, the position only for Phong shading and its AOV, the perspective-correct
    weights only for perspective interpolation, the position and the depth; the colour is the same bits
    whichever AOVs are asked for.

    The AOVs ``depth``, ``position``, ``normal`` and ``object_id`` come from the pixel's representative
    sample: the most frequent label (object index + 1, background 0) among its K × K samples, ties to
    the label met first in order of distance to the pixel centre, and of that label the sample nearest
    the centre; 0 where that label is the background. Returns float32 (H, W[, 3]) arrays: ``rgb`` and each
    of ``aovs`` (:data:`harness.vocabulary.RASTER_AOVS`: ``ambient``, ``diffuse``, ``specular``, ``depth``,
    ``position``, ``normal``, ``object_id``, ``coverage``).
    """
    height, width = visibility.raster_id.shape[0] // visibility.ssaa, visibility.raster_id.shape[1] // visibility.ssaa
    wanted = set(aovs)
    terms = bool(wanted & {"ambient", "diffuse", "specular"})
    if program.shader != PHONG and (terms != program.terms or ("normal" in wanted) != program.normals):
        raise ValueError("program: its varyings were built for other AOVs than asked for")
    none3, none1 = np.zeros((1, 1, 3), np.float32), np.zeros((1, 1), np.float32)

    def image(name: str, channels: int) -> np.ndarray:
        if name == "rgb" or name in wanted or (name in ("ambient", "diffuse", "specular") and terms):
            return np.zeros((height, width, 3) if channels == 3 else (height, width), np.float32)
        return none3 if channels == 3 else none1

    out = {name: image(name, 3) for name in ("rgb", "ambient", "diffuse", "specular", "position", "normal")}
    out.update({name: image(name, 1) for name in ("depth", "object_id", "coverage")})
    wants = np.array([terms, "normal" in wanted, "depth" in wanted, "position" in wanted, "object_id" in wanted,
                      "coverage" in wanted])
    if len(raster) and program.shader != PHONG and not wanted:
        _shade_colours(visibility.raster_id, raster.p_screen, raster.inv_w, raster.face, raster.bary_index,
                       raster.bary, faces, program.vertex_varyings, program.face_varyings, visibility.ssaa,
                       interp == "perspective", program.shader, out["rgb"])
    elif len(raster):
        _shade_pixels(visibility.raster_id, raster.p_screen, raster.inv_w, raster.face, raster.bary_index,
                      raster.bary, faces, p_world, face_object, program.vertex_varyings, program.face_varyings,
                      visibility.ssaa, interp == "perspective", centre_order(visibility.ssaa), program.shader,
                      program.uniforms, wants, out["rgb"], out["ambient"], out["diffuse"], out["specular"],
                      out["depth"], out["position"], out["normal"], out["object_id"], out["coverage"])
    return {name: image for name, image in out.items() if name == "rgb" or name in wanted}
