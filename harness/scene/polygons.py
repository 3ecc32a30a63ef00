"""Polygons (an OBJ's faces) as triangles: each polygon is projected onto its best-fit plane (the plane of its
Newell normal) and ear-clipped there, so that a non-convex face covers its own area and no more (a fan from
its first corner covers what lies outside a reflex corner). A convex polygon gives exactly the fan
``(0, k, k+1)``, as the ear-clipping below finds its ears in that order; a polygon that crosses itself has no
triangulation that covers it once, and is refused.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PolygonError(Exception):
    """Polygon ``index`` (of the corners given) has no triangulation: ``reason`` says why."""

    index: int
    reason: str


def newell_normals(points: np.ndarray) -> np.ndarray:
    """The Newell normals of polygons ``points`` (P, n, 3): twice the vector area, whose direction is that of
    the best-fit plane and follows the corners' order (right-handed), whatever the polygon's shape."""
    following = np.roll(points, -1, axis=1)
    a, b = points - points.mean(axis=1, keepdims=True), following - points.mean(axis=1, keepdims=True)
    return np.cross(a, b).sum(axis=1)


def _planar(points: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Polygons ``points`` (P, n, 3) in 2-D coordinates of the plane of their ``normals``, oriented so that
    each polygon is counter-clockwise (positive area)."""
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    # Any axis not along the normal gives a basis; the one least aligned with it is the best conditioned.
    axis = np.eye(3)[np.argmin(np.abs(unit), axis=1)]
    u = np.cross(axis, unit)
    u /= np.linalg.norm(u, axis=1, keepdims=True)
    v = np.cross(unit, u)
    centred = points - points.mean(axis=1, keepdims=True)
    return np.stack([np.einsum("pnk,pk->pn", centred, u), np.einsum("pnk,pk->pn", centred, v)], axis=-1)


def _convex(xy: np.ndarray) -> np.ndarray:
    """Which of the counter-clockwise polygons ``xy`` (P, n, 2) are strictly convex: every corner turns left
    and the turns add up to one full turn (a pentagram turns left at every corner too, twice around)."""
    edges = np.roll(xy, -1, axis=1) - xy
    following = np.roll(edges, -1, axis=1)
    cross = edges[..., 0] * following[..., 1] - edges[..., 1] * following[..., 0]
    dot = (edges * following).sum(axis=-1)
    turning = np.arctan2(cross, dot).sum(axis=1)
    return (cross > 0).all(axis=1) & (np.abs(turning - 2 * np.pi) < np.pi)


def _orientation(a, b, c) -> float:
    return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])


def _crossing(xy: np.ndarray) -> tuple[int, int] | None:
    """The first two edges of polygon ``xy`` (n, 2) that cross each other (at a point inside both), or None.
    Edge k runs from corner k to corner k+1; edges that share a corner never cross in this sense."""
    start, end = xy, np.roll(xy, -1, axis=0)

    def side(r):  # orientation of (start of edge i, end of edge i, r[j]) at [i, j]
        d = end - start
        return d[:, None, 0] * (r[None, :, 1] - start[:, None, 1]) - d[:, None, 1] * (r[None, :, 0] - start[:, None, 0])

    straddles = side(start) * side(end) < 0  # [i, j]: the ends of edge j lie on either side of edge i's line
    hits = np.argwhere(np.triu(straddles & straddles.T))
    return (int(hits[0, 0]), int(hits[0, 1])) if len(hits) else None


def ear_clip(xy: np.ndarray) -> list[tuple[int, int, int]]:
    """Triangles (corner indices) of the simple counter-clockwise polygon ``xy`` (n, 2), n - 2 of them, each
    counter-clockwise. Ears are sought from corner 1 on, so that a convex polygon gives the fan ``(0, k, k+1)``.
    A corner on the line of its neighbours is clipped as a zero-area ear only when no other ear is left.

    Raises
    ------
    ValueError
        When no ear is left (a polygon that overlaps itself).
    """
    remaining = list(range(len(xy)))
    triangles = []
    while len(remaining) > 3:
        ear = _find_ear(xy, remaining, strict=True)
        if ear is None:
            ear = _find_ear(xy, remaining, strict=False)
        if ear is None:
            raise ValueError("it overlaps itself: no corner of it can be cut off as a triangle")
        m = len(remaining)
        triangles.append((remaining[ear - 1], remaining[ear], remaining[(ear + 1) % m]))
        del remaining[ear]
    triangles.append(tuple(remaining))
    return triangles


def _find_ear(xy: np.ndarray, remaining: list[int], *, strict: bool) -> int | None:
    """The position in ``remaining`` of the first ear from position 1 on: a corner turning left (``strict``;
    else one on the line of its neighbours) whose triangle holds no other remaining corner, not even on its
    border (a corner on the diagonal would make the triangles overlap), except copies of the ear's own ends."""
    m = len(remaining)
    for k in range(1, m + 1):
        position = k % m
        a, b, c = (xy[remaining[(position + d) % m]] for d in (-1, 0, 1))
        area = _orientation(a, b, c)
        if (area <= 0) if strict else (area != 0):
            continue
        if strict and any(_inside(xy[i], a, b, c) for i in remaining
                          if not (np.array_equal(xy[i], a) or np.array_equal(xy[i], b) or np.array_equal(xy[i], c))):
            continue
        return position
    return None


def _inside(p, a, b, c) -> bool:
    """Whether ``p`` lies inside the counter-clockwise triangle ``abc`` or on its border."""
    return _orientation(a, b, p) >= 0 and _orientation(b, c, p) >= 0 and _orientation(c, a, p) >= 0


def triangulate(positions: np.ndarray, corners: np.ndarray, sizes: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Triangles (T, 3) of polygons, and the polygon each comes from (T,), in the polygons' order.

    ``corners`` (C,) are vertex indices into ``positions`` (V, 3), polygon after polygon, ``sizes`` (P,) the
    number of corners of each (>= 3). Triangles, convex polygons and polygons of zero area that do not cross
    themselves (they draw nothing whichever way they are cut) are fans from their first corner; the others
    are ear-clipped in the plane of their Newell normal.

    Raises
    ------
    PolygonError
        For the first polygon that crosses itself or cannot be ear-clipped.
    """
    sizes = np.asarray(sizes, dtype=np.int64)
    starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
    counts = sizes - 2
    first = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int64)
    triangles = np.empty((int(counts.sum()), 3), dtype=np.int64)
    for n in np.unique(sizes):
        which = np.flatnonzero(sizes == n)
        local = _fan(n)  # (n-2, 3) corner positions within a polygon
        if n > 3:
            points = positions[corners[starts[which, None] + np.arange(n)]]
            normals = newell_normals(points)
            flat = ~(np.abs(normals).max(axis=1) > 0)
            convex = np.zeros(len(which), dtype=bool)
            if (~flat).any():
                convex[~flat] = _convex(_planar(points[~flat], normals[~flat]))
            for k in np.flatnonzero(flat):
                _refuse_crossing(points[k], int(which[k]))
            for k in np.flatnonzero(~flat & ~convex):
                polygon = int(which[k])
                clipped = _clip(points[k], normals[k], polygon)
                rows = first[polygon] + np.arange(n - 2)
                triangles[rows] = corners[starts[polygon] + clipped]
            which = which[flat | convex]
        rows = first[which, None] + np.arange(n - 2)
        triangles[rows] = corners[starts[which, None, None] + local[None]]
    return triangles, np.repeat(np.arange(len(sizes)), counts)


def _fan(n: int) -> np.ndarray:
    k = np.arange(1, n - 1)
    return np.stack([np.zeros_like(k), k, k + 1], axis=1)


def _check_crossing(xy: np.ndarray, polygon: int) -> None:
    """A PolygonError naming ``polygon`` when its corners ``xy`` (n, 2) make edges that cross."""
    crossing = _crossing(xy)
    if crossing is not None:
        i, j = crossing
        n = len(xy)
        raise PolygonError(polygon, f"the polygon crosses itself (its edge from corner {i + 1} to {(i + 1) % n + 1}"
                                    f" crosses the edge from corner {j + 1} to {(j + 1) % n + 1})")


def _refuse_crossing(points: np.ndarray, polygon: int) -> None:
    """For a polygon ``points`` (n, 3) of zero vector area: a PolygonError when it crosses itself (a bowtie's
    two halves cancel), seen in the plane of its largest fan triangle; none when its corners are collinear."""
    fan = np.cross(points[1:-1] - points[0], points[2:] - points[0])
    largest = fan[np.argmax(np.linalg.norm(fan, axis=1))]
    if np.abs(largest).max() > 0:
        _check_crossing(_planar(points[None], largest[None])[0], polygon)


def _clip(points: np.ndarray, normal: np.ndarray, polygon: int) -> np.ndarray:
    """The ear-clipped triangles (n-2, 3, corner positions) of one polygon ``points`` (n, 3), or a
    PolygonError naming ``polygon``."""
    xy = _planar(points[None], normal[None])[0]
    _check_crossing(xy, polygon)
    try:
        return np.asarray(ear_clip(xy), dtype=np.int64)
    except ValueError as exc:
        raise PolygonError(polygon, f"the polygon cannot be cut into triangles: {exc}") from None
