"""Shadow rays against the scene's triangles: a bounding-volume hierarchy and an any-hit query.

Shadows are ray casts, not shadow maps, so that they are tested exactly as Mitsuba tests them: the ray
leaves the surface point offset along the geometric normal by ``(1 + max|p|)·RAY_EPSILON`` towards the
light's side and stops ``SHADOW_EPSILON`` (relative) short of a point light (Mitsuba's
``Interaction::spawn_ray_to``, include/mitsuba/render/interaction.h, with the single-precision epsilons
of include/mitsuba/core/math.h, defined in :mod:`harness.shading.visibility`); a ray to a directional light
is unbounded. Everything here is float64.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba as nb
import numpy as np

from harness import kernel_cache

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)

_LEAF = 4
STACK_DEPTH = 128  # BVH depth is about log2(F / _LEAF) <= 40 for any mesh that fits in memory


@dataclass(frozen=True)
class BVH:
    """Axis-aligned box hierarchy over triangles (float64).

    Node i has box ``[box_min[i], box_max[i]]``; an inner node (``count[i] == 0``) has children
    ``first[i]`` and ``first[i] + 1``; a leaf holds triangles ``first[i] … first[i] + count[i] − 1`` of
    ``v0``, ``e1`` = v1 − v0, ``e2`` = v2 − v0 (triangles in BVH order).
    """

    box_min: np.ndarray
    box_max: np.ndarray
    first: np.ndarray
    count: np.ndarray
    v0: np.ndarray
    e1: np.ndarray
    e2: np.ndarray


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _before(a, b):
    """a sorts strictly before b, NaN last (NumPy's order)."""
    return a < b or (b != b and a == a)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _sort_segment(order, keys, start, stop, spare_order, spare_keys):
    """Sort ``order[start:stop]`` by ``keys[start:stop]`` (moved with it), stably, NaN last: NumPy's mergesort
    order, bottom-up, in scalar loops (np.argsort costs seconds of compiling)."""
    src_o, src_k, dst_o, dst_k = order, keys, spare_order, spare_keys
    width = 1
    n = stop - start
    while width < n:
        for left in range(start, stop, 2 * width):
            mid, right = min(left + width, stop), min(left + 2 * width, stop)
            i, j = left, mid
            for k in range(left, right):
                if j < right and (i >= mid or _before(src_k[j], src_k[i])):
                    dst_o[k], dst_k[k] = src_o[j], src_k[j]
                    j += 1
                else:
                    dst_o[k], dst_k[k] = src_o[i], src_k[i]
                    i += 1
        src_o, src_k, dst_o, dst_k = dst_o, dst_k, src_o, src_k
        width *= 2
    if src_o is not order:  # the sorted run ended in the spare arrays
        for k in range(start, stop):
            order[k] = src_o[k]


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _build(tri_min, tri_max, centroid, order, box_min, box_max, first, count, todo, keys, spare_order, spare_keys):
    """Median splits along the longest axis of the centroids' box, into the arrays given (:func:`build_bvh`);
    returns the node count."""
    n = centroid.shape[0]
    for i in range(n):
        order[i] = i
    todo[0, 0], todo[0, 1], todo[0, 2] = 0, 0, n  # node, start, stop
    n_todo, n_nodes = 1, 1
    while n_todo > 0:
        n_todo -= 1
        node, start, stop = todo[n_todo, 0], todo[n_todo, 1], todo[n_todo, 2]
        axis, widest, nan = 0, -np.inf, False
        for q in range(3):
            lo, hi, clo, chi = np.inf, -np.inf, np.inf, -np.inf
            for i in range(start, stop):
                t = order[i]
                lo, hi = min(lo, tri_min[t, q]), max(hi, tri_max[t, q])
                clo, chi = min(clo, centroid[t, q]), max(chi, centroid[t, q])
            box_min[node, q], box_max[node, q] = lo, hi
            extent = chi - clo
            if not nan and (extent != extent or extent > widest):  # np.argmax's: the first NaN, else the first max
                axis, widest, nan = q, extent, extent != extent
        if stop - start <= _LEAF or widest <= 0.0:
            first[node], count[node] = start, stop - start
            continue
        for i in range(start, stop):
            keys[i] = centroid[order[i], axis]
        _sort_segment(order, keys, start, stop, spare_order, spare_keys)
        mid = (start + stop) // 2
        first[node] = n_nodes
        todo[n_todo, 0], todo[n_todo, 1], todo[n_todo, 2] = n_nodes, start, mid
        todo[n_todo + 1, 0], todo[n_todo + 1, 1], todo[n_todo + 1, 2] = n_nodes + 1, mid, stop
        n_todo += 2
        n_nodes += 2
    return n_nodes


def build_bvh(p_world: np.ndarray, faces: np.ndarray) -> BVH:
    """The hierarchy over the triangles ``p_world[faces]`` (zero-area triangles are never hit)."""
    tri = np.asarray(p_world, dtype=np.float64)[np.asarray(faces)]
    if len(tri) == 0:
        tri = np.full((1, 3, 3), np.inf)  # one unreachable triangle keeps the arrays non-empty
    n = len(tri)
    max_nodes = 2 * n + 1
    order, spare_order = np.empty(n, np.int64), np.empty(n, np.int64)
    keys, spare_keys = np.empty(n), np.empty(n)
    box_min, box_max = np.empty((max_nodes, 3)), np.empty((max_nodes, 3))
    first, count = np.zeros(max_nodes, np.int64), np.zeros(max_nodes, np.int64)
    n_nodes = _build(tri.min(axis=1), tri.max(axis=1), tri.mean(axis=1), order, box_min, box_max, first, count,
                     np.empty((max_nodes, 3), np.int64), keys, spare_order, spare_keys)
    tri = tri[order]
    return BVH(box_min[:n_nodes].copy(), box_max[:n_nodes].copy(), first[:n_nodes].copy(), count[:n_nodes].copy(),
               np.ascontiguousarray(tri[:, 0]), np.ascontiguousarray(tri[:, 1] - tri[:, 0]),
               np.ascontiguousarray(tri[:, 2] - tri[:, 0]))


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _slab(box_min, box_max, node, o, inv_d, tmax):
    """Does the ray segment [0, tmax] meet the node's box? (An axis with d = 0 tests the origin instead.)"""
    near, far = 0.0, tmax
    for q in range(3):
        if inv_d[q] == 0.0:  # marks d[q] == 0
            if o[q] < box_min[node, q] or o[q] > box_max[node, q]:
                return False
            continue
        t0, t1 = (box_min[node, q] - o[q]) * inv_d[q], (box_max[node, q] - o[q]) * inv_d[q]
        near = max(near, min(t0, t1))
        far = min(far, max(t0, t1))
    return near <= far


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _hits(v0, e1, e2, t, ox, oy, oz, dx, dy, dz, tmax):
    """Möller–Trumbore: does the ray hit triangle t at 0 < distance < tmax?"""
    px = dy * e2[t, 2] - dz * e2[t, 1]
    py = dz * e2[t, 0] - dx * e2[t, 2]
    pz = dx * e2[t, 1] - dy * e2[t, 0]
    det = e1[t, 0] * px + e1[t, 1] * py + e1[t, 2] * pz
    if det == 0.0 or not np.isfinite(det):
        return False
    inv = 1.0 / det
    sx, sy, sz = ox - v0[t, 0], oy - v0[t, 1], oz - v0[t, 2]
    u = (sx * px + sy * py + sz * pz) * inv
    if u < 0.0 or u > 1.0:
        return False
    qx = sy * e1[t, 2] - sz * e1[t, 1]
    qy = sz * e1[t, 0] - sx * e1[t, 2]
    qz = sx * e1[t, 1] - sy * e1[t, 0]
    v = (dx * qx + dy * qy + dz * qz) * inv
    if v < 0.0 or u + v > 1.0:
        return False
    dist = (e2[t, 0] * qx + e2[t, 1] * qy + e2[t, 2] * qz) * inv
    return 0.0 < dist < tmax


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def occluded(box_min, box_max, first, count, v0, e1, e2, stack, ox, oy, oz, dx, dy, dz, tmax):
    """Whether any triangle lies on the ray o + t·d, 0 < t < tmax (d need not be unit; t in units of |d|).

    ``stack`` is an int64 scratch array of ``STACK_DEPTH`` entries.
    """
    o = (ox, oy, oz)
    inv_d = (1.0 / dx if dx != 0.0 else 0.0, 1.0 / dy if dy != 0.0 else 0.0, 1.0 / dz if dz != 0.0 else 0.0)
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        node = stack[top]
        if not _slab(box_min, box_max, node, o, inv_d, tmax):
            continue
        if count[node] > 0:
            for t in range(first[node], first[node] + count[node]):
                if _hits(v0, e1, e2, t, ox, oy, oz, dx, dy, dz, tmax):
                    return True
        else:
            stack[top] = first[node]
            stack[top + 1] = first[node] + 1
            top += 2
    return False
