"""Exact shadow-ray tests against the scene's true shapes, in float64: the oracle's ``visibility``.

A point p is lit by a light when the segment from p towards the light (length ``dist``; unbounded for a
directional light) hits no object. Spheres, rectangles and cylinders are intersected analytically (the
same surfaces Mitsuba renders with ``geometry="analytic"``); teapots and meshes as triangles.

:func:`scene_visibility` is the oracle's answer. :func:`uncertain_visibility` also says where that answer is
certain for a backend: a float32 renderer starts its shadow ray elsewhere (Mitsuba and our rasterizer offset it
along the surface normal by ``(1 + max|p|)·RAY_EPSILON``; the oracle along the ray by ``ORACLE_RAY_OFFSET`` of the
scene's size) and intersects in float32, so a ray that passes an occluder's edge within that much, or leaves the
surface nearly tangentially, may be answered either way. The answer is certain where it is the same from every
such start and against every occluder grown and shrunk by the intersection's rounding.
"""

from __future__ import annotations

import numpy as np

from harness.scene import model as m

_U32 = 2.0**-24
#: Mitsuba's ``math::RayEpsilon<float>`` = 1500 · 2⁻²⁴ and ``ShadowEpsilon`` = 10 · RayEpsilon
#: (include/mitsuba/core/math.h): a float32 shadow ray leaves the surface (1 + max|p|)·RAY_EPSILON along its
#: normal and stops SHADOW_EPSILON (relative) short of a point light. The rasterizer spawns its rays alike.
RAY_EPSILON = 1500.0 * _U32
SHADOW_EPSILON = 10.0 * RAY_EPSILON
#: The oracle's float64 shadow rays start this far (relative to the scene size) along the ray, so that a
#: surface does not shadow itself through rounding.
ORACLE_RAY_OFFSET = 1e-5
#: A float32 backend's shadow ray starts up to this many float32 ulps of (1 + max|p|) off the surface, along
#: its normal (the 1 is the scene's length unit, :meth:`~harness.scene.model.Scene.length_unit`): RAY_EPSILON,
#: doubled for the float32 rounding of the point it starts from and of its direction over the ray.
SPAWN_ULPS = 2.0 * RAY_EPSILON / _U32
#: How much an occluder may appear grown or shrunk to a float32 intersection routine, in float32 ulps of the
#: scene's extent (1 + its largest coordinate): the ray's origin and direction and the shape's parameters are
#: each rounded, and the hit test compares products of them; 64 covers a few dozen such roundings.
INTERSECT_ULPS = 64.0


def _sphere_hits(o, d, tmax, sphere: m.Sphere, eps, grow=0.0):
    oc = o - np.asarray(sphere.center)
    b = np.einsum("ij,ij->i", oc, d)
    c = np.einsum("ij,ij->i", oc, oc) - max(sphere.radius + grow, 0.0)**2
    disc = b * b - c
    hit = np.zeros(len(o), dtype=bool)
    ok = disc >= 0
    root = np.sqrt(np.where(ok, disc, 0.0))
    for t in (-b - root, -b + root):
        hit |= ok & (t > eps) & (t < tmax)
    return hit


def _rectangle_hits(o, d, tmax, rect: m.Rectangle, eps, grow=0.0):
    u, v, n = rect.frame()
    denom = d @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        t = ((np.asarray(rect.center) - o) @ n) / denom
    p = o + t[:, None] * d - np.asarray(rect.center)
    inside = (np.abs(p @ u) <= rect.size[0] / 2 + grow) & (np.abs(p @ v) <= rect.size[1] / 2 + grow)
    return (np.abs(denom) > 0) & (t > eps) & (t < tmax) & inside


def _cylinder_hits(o, d, tmax, cyl: m.Cylinder, eps, grow=0.0):
    p0, p1 = np.asarray(cyl.p0), np.asarray(cyl.p1)
    length = np.linalg.norm(p1 - p0)
    w = (p1 - p0) / length
    oc = o - p0
    d_perp = d - np.outer(d @ w, w)
    o_perp = oc - np.outer(oc @ w, w)
    a = np.einsum("ij,ij->i", d_perp, d_perp)
    b = np.einsum("ij,ij->i", o_perp, d_perp)
    c = np.einsum("ij,ij->i", o_perp, o_perp) - max(cyl.radius + grow, 0.0)**2
    disc = b * b - a * c
    ok = (disc >= 0) & (a > 0)
    root = np.sqrt(np.where(ok, disc, 0.0))
    hit = np.zeros(len(o), dtype=bool)
    with np.errstate(divide="ignore", invalid="ignore"):
        for t in ((-b - root) / a, (-b + root) / a):
            h = (oc + t[:, None] * d) @ w
            hit |= ok & (t > eps) & (t < tmax) & (h >= -grow) & (h <= length + grow)
    return hit


def _triangle_hits(o, d, tmax, tri, eps, grow=0.0, chunk: int = 256):
    """Möller–Trumbore. ``grow`` moves each edge outwards by that distance (inwards if negative): the
    barycentric tolerance is ``grow`` over the triangle's smallest altitude."""
    a, b, c = (tri.p_world[tri.faces[:, k]] for k in range(3))
    e1, e2 = b - a, c - a
    if grow:
        area2 = np.linalg.norm(np.cross(e1, e2), axis=1)
        longest = np.maximum.reduce([np.linalg.norm(e1, axis=1), np.linalg.norm(e2, axis=1),
                                     np.linalg.norm(c - b, axis=1)])
        with np.errstate(divide="ignore", invalid="ignore"):
            slack = np.where(area2 > 0, grow * longest / area2, 0.0)  # grow / (smallest altitude)
    else:
        slack = np.zeros(len(a))
    hit = np.zeros(len(o), dtype=bool)
    for s in range(0, len(a), chunk):  # rays × a chunk of triangles
        ea, eb, ec, es = a[s:s + chunk], e1[s:s + chunk], e2[s:s + chunk], slack[s:s + chunk][None]
        pvec = np.cross(d[:, None], ec[None])
        det = np.einsum("rtk,tk->rt", pvec, eb)
        with np.errstate(divide="ignore", invalid="ignore"):
            inv = 1.0 / det
            tvec = o[:, None] - ea[None]
            uu = np.einsum("rtk,rtk->rt", tvec, pvec) * inv
            qvec = np.cross(tvec, eb[None])
            vv = np.einsum("rk,rtk->rt", d, qvec) * inv
            t = np.einsum("rtk,tk->rt", qvec, ec) * inv
            ok = ((np.abs(det) > 0) & (uu >= -es) & (vv >= -es) & (uu + vv <= 1 + es) & (t > eps)
                  & (t < tmax[:, None]))
        hit |= ok.any(axis=1)
    return hit


def _blocked(scene: m.Scene, geometry: str, o, d, tmax, eps, grow=0.0) -> np.ndarray:
    blocked = np.zeros(len(o), dtype=bool)
    for obj in scene.objects:
        if geometry == "mesh":
            blocked |= _triangle_hits(o, d, tmax, obj.triangulate(), eps, grow)
        elif isinstance(obj, m.Sphere):
            blocked |= _sphere_hits(o, d, tmax, obj, eps, grow)
        elif isinstance(obj, m.Rectangle):
            blocked |= _rectangle_hits(o, d, tmax, obj, eps, grow)
        elif isinstance(obj, m.Cylinder):
            blocked |= _cylinder_hits(o, d, tmax, obj, eps, grow)
        else:
            blocked |= _triangle_hits(o, d, tmax, obj.triangulate(), eps, grow)
    return blocked


def _check_geometry(geometry: str) -> None:
    if geometry not in ("analytic", "mesh"):
        raise ValueError(f"geometry: must be 'analytic' or 'mesh', got {geometry!r}")


def _segments(p_world, to_light, dist, eps):
    o = np.asarray(p_world, dtype=np.float64).reshape(-1, 3)
    d = np.asarray(to_light, dtype=np.float64).reshape(-1, 3)
    tmax = np.where(np.isfinite(dist), np.asarray(dist, dtype=np.float64).reshape(-1) - eps, np.inf)
    return o, d, tmax


def scene_visibility(scene: m.Scene, *, geometry: str = "analytic"):
    """A ``visibility(light, p_world, to_light, dist)`` callable for :func:`harness.shading.shade`.

    ``geometry="mesh"`` tests every object as its triangulation (what Mitsuba's ``geometry="mesh"``
    references and the rasterizer see) instead of the exact analytic shapes.
    """
    _check_geometry(geometry)
    _, radius = scene.bounding_sphere()
    eps = ORACLE_RAY_OFFSET * radius

    def visibility(light: m.Light, p_world, to_light, dist):
        o, d, tmax = _segments(p_world, to_light, dist, eps)
        return ~_blocked(scene, geometry, o, d, tmax, eps).reshape(np.shape(dist))

    return visibility


class UncertainVisibility:
    """The oracle's visibility, and where a float32 backend must give the same answer (module docstring).

    Called as ``visibility(light, p_world, to_light, dist)`` it is :func:`scene_visibility` (what
    :func:`harness.shading.shade` takes); :meth:`uncertain` adds the certainty the error model needs.
    """

    def __init__(self, scene: m.Scene, geometry: str = "analytic"):
        _check_geometry(geometry)
        center, radius = scene.bounding_sphere()
        self.scene, self.geometry = scene, geometry
        self.eps = ORACLE_RAY_OFFSET * radius
        # The backends render in units of the scene's length unit: its "1 +" is that unit here.
        self.unit = scene.length_unit()
        self.grow = INTERSECT_ULPS * _U32 * (self.unit + float(np.abs(center).max() + radius))
        self._oracle = scene_visibility(scene, geometry=geometry)

    def __call__(self, light: m.Light, p_world, to_light, dist):
        return self._oracle(light, p_world, to_light, dist)

    def uncertain(self, light: m.Light, p_world, to_light, dist, normal) -> tuple[np.ndarray, np.ndarray]:
        """(lit, certain) per point. The ray is also cast from p offset along the ``normal`` (turned to the
        light's side) by a backend's spawn offset (SPAWN_ULPS), and from there a further twice that along the
        ray, each time against the occluders grown and shrunk by INTERSECT_ULPS of the scene's extent: the
        answer is certain when every grown cast is lit, or every shrunk cast blocked."""
        lit = np.asarray(self(light, p_world, to_light, dist)).reshape(-1)
        o, d, tmax = _segments(p_world, to_light, dist, self.eps)
        n = np.asarray(normal, dtype=np.float64).reshape(-1, 3)
        n = n * np.where(np.einsum("ij,ij->i", n, d) < 0, -1.0, 1.0)[:, None]
        offset = SPAWN_ULPS * _U32 * (self.unit + np.abs(o).max(axis=1))
        surely_lit, surely_blocked = lit.copy(), ~lit
        for start in (o + offset[:, None] * n, o + offset[:, None] * (n + 2 * d)):
            reach = tmax - np.einsum("ij,ij->i", start - o, d)
            surely_lit &= ~_blocked(self.scene, self.geometry, start, d, reach + self.grow, 0.0, self.grow)
            surely_blocked &= _blocked(self.scene, self.geometry, start, d, reach - self.grow, 0.0, -self.grow)
        return lit, surely_lit | surely_blocked


def uncertain_visibility(scene: m.Scene, *, geometry: str = "analytic") -> UncertainVisibility:
    """The oracle's visibility with the certainty of each answer (for the error model's ``term_bounds``)."""
    return UncertainVisibility(scene, geometry)
