"""Tile binning and scan conversion: screen-space triangles → the visibility buffer.

1. :func:`bin_triangles`: triangles listed per screen tile, in triangle order.
2. :func:`rasterize`: tiles in parallel; float64 edge functions with a top-left fill rule; a z-buffer on
   1/W (W = camera-space depth; larger 1/W is nearer; strict comparison, so of two triangles at exactly
   the same depth the one listed first wins). Back faces are rasterized like front faces. The result is a
   visibility buffer: the winning raster triangle per sample.

Watertightness: an edge function is always evaluated from the edge's lexicographically smaller end point
(x, then y) and negated as needed, so two triangles sharing an edge compute bit-identical values of
opposite sign at every sample; a sample exactly on the edge (value 0) belongs to the triangle for which
the edge is a top or left edge, of which there is exactly one. Samples: the K × K ordered grid of
:func:`harness.raster.camera.sample_offsets`. The edge functions (:func:`triangle_edges`, :func:`edge_value`)
are shared with the fragment stage, which computes its barycentric weights from them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from harness import kernel_cache, threads
from harness.raster.clip import RasterTriangles, area2

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)

#: Tile side in samples: a tile's depth and id buffers (16 KiB) stay in L1/L2 cache.
TILE = 32
#: Slack (in samples) of the per-row column ranges of :func:`_narrow`, which only skip samples that are
#: certainly outside; the crossing points it bounds are computed to ~1e-10 samples.
_SPAN_MARGIN = 1e-3
#: Triangles whose sample bounding box spans at least this many columns beyond the first have each row
#: narrowed to the columns between their edges' crossings (:func:`_narrow`); narrower ones test their two
#: samples per row directly (the crossings cost three divisions per triangle).
_NARROW_FROM = 2
#: The fewest triangles, and sample rows, per chunk of a parallel stage (:func:`harness.threads.run`).
_GRAIN, _GRAIN_ROWS = 2048, 16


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


# ---------------------------------------------------------------------------------------------------------
# Triangle setup, shared by the rasterizer and the fragment stage

#: The fields of an edge tuple (:func:`_edge`).
_SX, _SY, _DX, _DY, _SIGN, _TOP_LEFT = range(6)

@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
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


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _inside(e, top_left):
    return e > 0.0 or (e == 0.0 and top_left)


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def triangle_edges(xy, r):
    """The three edges (:func:`_edge`) of raster triangle r, each opposite the vertex after its end."""
    x0, y0 = xy[r, 0, 0], xy[r, 0, 1]
    x1, y1 = xy[r, 1, 0], xy[r, 1, 1]
    x2, y2 = xy[r, 2, 0], xy[r, 2, 1]
    orient = 1.0 if area2(x0, y0, x1, y1, x2, y2) > 0.0 else -1.0
    e0 = _edge(x0, y0, x1, y1, orient)  # opposite vertex 2
    e1 = _edge(x1, y1, x2, y2, orient)  # opposite vertex 0
    e2 = _edge(x2, y2, x0, y0, orient)  # opposite vertex 1
    return e0, e1, e2


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def edge_value(e, px, py):
    """Edge e's function at (px, py): positive inside; the same bits for both triangles sharing the edge."""
    return e[_SIGN] * (e[_DX] * (py - e[_SY]) - e[_DY] * (px - e[_SX]))


# ---------------------------------------------------------------------------------------------------------
# Binning and scan conversion


#: Slack (in samples) of the sample bounding box of a triangle: only samples whose centre lies within its
#: vertices' bounds can be inside it, and those bounds (xmin·K − ½ …) are computed to ~1e-10 samples (|p_screen|
#: <= the guard band, ~1e6 px); the samples kept are still tested exactly.
_BBOX_MARGIN = 1e-7


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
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


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _tile_ranges(start, stop, xy, ssaa, n_cols, n_rows, ranges):
    """Tile column and row ranges (R, 4) of raster triangles start … stop − 1's samples; empty (1, 0, 1, 0) when
    it has none."""
    for r in range(start, stop):
        c0, c1, r0, r1 = _sample_bbox(xy, r, ssaa, n_cols, n_rows)
        if c0 > c1 or r0 > r1:
            ranges[r, 0], ranges[r, 1], ranges[r, 2], ranges[r, 3] = 1, 0, 1, 0
        else:
            ranges[r, 0], ranges[r, 1], ranges[r, 2], ranges[r, 3] = c0 // TILE, c1 // TILE, r0 // TILE, r1 // TILE


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _bin(start, stop, ranges, tiles_x, tiles_y, band_rows, fill, entries, write):
    """Bands start … stop − 1 of ``band_rows`` tile rows: without ``write``, count each tile's triangles into
    ``fill[tile + 1]``; with it, list them in ``entries`` from ``fill[tile]`` (the running sums) on.

    A band is filled by one thread walking every triangle in order, so that the entries stay in triangle
    order within each tile (the depth test breaks ties by it) and no two threads write the same tile.
    """
    for band in range(start, stop):
        lo, hi = band * band_rows, min(tiles_y, (band + 1) * band_rows)
        for r in range(ranges.shape[0]):
            for ty in range(max(ranges[r, 2], lo), min(ranges[r, 3] + 1, hi)):
                for tx in range(ranges[r, 0], ranges[r, 1] + 1):
                    t = ty * tiles_x + tx
                    if write:
                        entries[fill[t]] = r
                        fill[t] += 1
                    else:
                        fill[t + 1] += 1


def bin_triangles(raster: RasterTriangles, n_cols: int, n_rows: int, ssaa: int) -> tuple[np.ndarray, np.ndarray]:
    """Per-tile lists of raster triangles: (offsets (T+1,), entries), tiles row-major, ``TILE`` samples wide."""
    tiles_x, tiles_y = -(-n_cols // TILE), -(-n_rows // TILE)
    ranges = np.empty((len(raster), 4), np.int64)
    threads.run(_tile_ranges, len(raster), raster.p_screen, ssaa, n_cols, n_rows, ranges, grain=_GRAIN)
    bands = min(threads.thread_count(), tiles_y)
    band_rows = -(-tiles_y // bands)
    counts = np.zeros(tiles_x * tiles_y + 1, np.int64)
    no_entries = np.empty(0, np.int64)
    threads.run(_bin, bands, ranges, tiles_x, tiles_y, band_rows, counts, no_entries, False)
    offsets = np.cumsum(counts)
    fill = offsets[:-1].copy()
    entries = np.empty(offsets[-1], np.int64)
    threads.run(_bin, bands, ranges, tiles_x, tiles_y, band_rows, fill, entries, True)
    return offsets, entries


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _crossing(e, ssaa):
    """The edge's zero crossing on sample row ``row`` is at column coordinate A + B·row; returns (A, B).

    (B is NaN for an edge parallel to the rows.) Used only to narrow the columns tested per row.
    """
    sx, sy, dx, dy = e[_SX], e[_SY], e[_DX], e[_DY]
    if dy == 0.0:
        return 0.0, np.nan
    slope = dx / dy
    return ssaa * sx - 0.5 + slope * (0.5 - ssaa * sy), slope


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _bound_side(e):
    """Which side of its crossing an edge keeps on a sample row: 1 the columns right of it (the value grows
    with x), −1 those left of it, 0 none (an edge parallel to the rows keeps all or none of a row)."""
    if e[_DY] == 0.0:
        return 0
    return 1 if e[_SIGN] * e[_DY] < 0.0 else -1


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _narrow(e, side, q, a, b, row, left, right):
    """The row's crossing bounds (left, right) in column coordinates narrowed by edge e; (inf, −inf) where
    e, parallel to the rows, keeps none of it. ``q`` is the row's part of the edge value, (a, b) from
    :func:`_crossing`. Only a speed-up: the columns kept are still tested exactly. A NaN crossing (an
    overflowing slope) narrows nothing."""
    if side == 0:
        if not _inside(e[_SIGN] * q, e[_TOP_LEFT]):
            return np.inf, -np.inf
        return left, right
    x = a + b * row
    if side > 0:
        if x > left:
            left = x
    elif x < right:
        right = x
    return left, right


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _rasterize(start, stop, xy, iw, offsets, entries, ssaa, n_cols, n_rows, raster_id, count, counting, tile):
    """Tiles start … stop − 1 scan-converted into ``raster_id`` (and ``count``, when ``counting``); ``tile``: a
    tile's id and depth buffers (:func:`_tile_buffers`)."""
    tile_id, tile_depth = tile
    tiles_x = (n_cols + TILE - 1) // TILE
    inv_k = 1.0 / ssaa
    for t in range(start, stop):
        tc0, tr0 = (t % tiles_x) * TILE, (t // tiles_x) * TILE
        tc1, tr1 = min(tc0 + TILE, n_cols) - 1, min(tr0 + TILE, n_rows) - 1
        for row in range(TILE):
            for col in range(TILE):
                tile_id[row, col] = -1
                tile_depth[row, col] = 0.0  # 1/W; 0 is infinitely far
        for e in range(offsets[t], offsets[t + 1]):
            r = entries[e]
            c0, c1, r0, r1 = _sample_bbox(xy, r, ssaa, n_cols, n_rows)
            c0, c1, r0, r1 = max(c0, tc0), min(c1, tc1), max(r0, tr0), min(r1, tr1)
            if c0 > c1 or r0 > r1:
                continue
            e0, e1, e2 = triangle_edges(xy, r)
            iw0, iw1, iw2 = iw[r, 0], iw[r, 1], iw[r, 2]
            # The three edge values sum to twice the area (non-zero: zero-area triangles were dropped).
            inv_area = 1.0 / abs(area2(xy[r, 0, 0], xy[r, 0, 1], xy[r, 1, 0], xy[r, 1, 1], xy[r, 2, 0], xy[r, 2, 1]))
            # Narrowing each row to the edges' crossings pays only for triangles wider than a few samples.
            narrow = c1 - c0 >= _NARROW_FROM
            if narrow:
                a0, b0 = _crossing(e0, ssaa)
                a1, b1 = _crossing(e1, ssaa)
                a2, b2 = _crossing(e2, ssaa)
                side0, side1, side2 = _bound_side(e0), _bound_side(e1), _bound_side(e2)
            for row in range(r0, r1 + 1):
                py = (row + 0.5) * inv_k
                # The row's part of each edge value, dx·(py − sy): the same bits for both owners of an edge.
                q0, q1, q2 = e0[_DX] * (py - e0[_SY]), e1[_DX] * (py - e1[_SY]), e2[_DX] * (py - e2[_SY])
                lo, hi = c0, c1
                if narrow:
                    # Columns between the edges' crossings, conservative by _SPAN_MARGIN samples (far more than
                    # the crossings' rounding); clamped to the box first, so that the casts cannot overflow.
                    left, right = -np.inf, np.inf
                    left, right = _narrow(e0, side0, q0, a0, b0, row, left, right)
                    left, right = _narrow(e1, side1, q1, a1, b1, row, left, right)
                    left, right = _narrow(e2, side2, q2, a2, b2, row, left, right)
                    lo = max(lo, int(np.ceil(min(max(left, c0 - 1.0), c1 + 1.0) - _SPAN_MARGIN)))
                    hi = min(hi, int(np.floor(min(max(right, c0 - 1.0), c1 + 1.0) + _SPAN_MARGIN)))
                for col in range(lo, hi + 1):
                    px = (col + 0.5) * inv_k
                    v0 = e0[_SIGN] * (q0 - e0[_DY] * (px - e0[_SX]))
                    if not _inside(v0, e0[_TOP_LEFT]):
                        continue
                    v1 = e1[_SIGN] * (q1 - e1[_DY] * (px - e1[_SX]))
                    if not _inside(v1, e1[_TOP_LEFT]):
                        continue
                    v2 = e2[_SIGN] * (q2 - e2[_DY] * (px - e2[_SX]))
                    if not _inside(v2, e2[_TOP_LEFT]):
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


def _tile_buffers() -> tuple[np.ndarray, np.ndarray]:
    return np.empty((TILE, TILE), np.int32), np.empty((TILE, TILE))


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
    threads.run(_rasterize, len(offsets) - 1, raster.p_screen, raster.inv_w, offsets, entries, ssaa, n_cols, n_rows,
                raster_id, count, count_fragments, scratch=_tile_buffers)
    return Visibility(raster_id, ssaa, count if count_fragments else None)


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _mark_visible(start, stop, raster_id, face_of, faces, face_seen, vertex_seen):
    for row in range(start, stop):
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
        threads.run(_mark_visible, visibility.raster_id.shape[0], visibility.raster_id, raster.face,
                    np.ascontiguousarray(faces, dtype=np.int64), face_seen, vertex_seen, grain=_GRAIN_ROWS)
    return face_seen, vertex_seen
