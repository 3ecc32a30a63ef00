"""Flat, Gouraud and Phong shaders: the seed's model evaluated where each shading method says.

They know nothing about triangles. Each is a :class:`ShaderProgram`: a vertex stage run here once per
vertex or face (points and normals in, varyings out) and a fragment stage, :func:`fragment`, which the
pipeline calls for every visible sample with the varyings it has interpolated there. Both produce the
model's three terms (ambient RGB, diffuse RGB, specular RGB):

- flat (:func:`flat_program`): one value per polygon, the model at its centroid with its geometric
  normal (oriented to agree with the vertex normals), V from the centroid;
- Gouraud (:func:`gouraud_program`): the model at every vertex with its vertex normal, V from that
  vertex; the fragments get these terms interpolated (the seed's scanline formulas are screen-space-
  linear interpolation);
- Phong (:func:`phong_program`): the vertex normals are interpolated; the model runs per fragment at the
  renormalised normal and the fragment's true (perspective-correct) position.

:func:`_illuminate` restates :func:`harness.shading.oracle.shade` line for line (cosθ <= 0: no light;
cosⁿα = exp(n·log1p(−|R−V|²/2)), 0 where cosα <= 0; for Blinn-Phong materials cosⁿβ = exp(n·log1p(−|N−H|²/2)),
H = unit(L + V), 0 where cosβ <= 0 or L + V = 0; spot cone 1 − cosψ = |axis + L|²/2 <= 1 − cos(cutoff),
falloff exp(e·log1p(−(1 − cosψ))); attenuation 1/(c0 + c1·d + c2·d²)), in the array dtype (float32 or
float64): every constant is read from a ``consts`` array of that dtype so that numba never promotes float32
arithmetic to float64. Shadow rays (:mod:`harness.raster.shadows`) are cast in float64. A zero normal (only
possible on degenerate geometry) receives the ambient term only, where the oracle would return NaN.

Extremes, as in the oracle: vector lengths are taken after scaling by the largest component, so lights
1e30 away or 1e-30 close keep their direction in float32 (squares would overflow or underflow); a point at
a light's position receives nothing from it; a zero coefficient or factor contributes an exact 0, even where
Ip·att overflowed to inf (which is then the correctly rounded result of an overflowing term).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from harness import kernel_cache, threads
from harness.raster.inputs import ShadingInputs
from harness.raster.layout import (
    BLINN_PHONG,
    DIRECTIONAL,
    L_ATTENUATION,
    L_AXIS,
    L_CONE,
    L_EXPONENT,
    L_INTENSITY,
    L_KIND,
    L_POS,
    L_SHADOWS,
    M_KA,
    M_KD,
    M_KS,
    M_MODEL,
    M_N,
    O_RGB,
    O_TERMS,
    OUT_FIELDS,
    SPOT,
    T_AMBIENT,
    T_DIFFUSE,
    T_SPECULAR,
    TERM_FIELDS,
)
from harness.raster.shadows import BVH, STACK_DEPTH, occluded
from harness.shading.visibility import RAY_EPSILON, SHADOW_EPSILON

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)

#: The fewest points per chunk of the vertex stage (:func:`harness.threads.run`).
_GRAIN = 1024
#: Shader ids of :func:`fragment`.
FLAT, GOURAUD, PHONG = 0, 1, 2


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _visible(lights, k, px, py, pz, ngx, ngy, ngz, lx, ly, lz, bvh, stack, unit):
    """Mitsuba's shadow ray from p (offset along the geometric normal ng) towards light k.

    ``unit`` is the scene's length unit (:meth:`harness.scene.model.Scene.length_unit`), in which Mitsuba
    renders it: its offset (1 + max|p|)·RAY_EPSILON in those units is (unit + max|p|)·RAY_EPSILON here.
    """
    px, py, pz = float(px), float(py), float(pz)
    ngx, ngy, ngz, lx, ly, lz = float(ngx), float(ngy), float(ngz), float(lx), float(ly), float(lz)
    mag = (unit + max(abs(px), abs(py), abs(pz))) * RAY_EPSILON
    if ngx * lx + ngy * ly + ngz * lz < 0:
        mag = -mag
    ox, oy, oz = px + mag * ngx, py + mag * ngy, pz + mag * ngz
    if lights[k, L_KIND] == DIRECTIONAL:
        dx, dy, dz, tmax = lx, ly, lz, np.inf
    else:
        dx, dy, dz = (float(lights[k, L_POS]) - ox, float(lights[k, L_POS + 1]) - oy,
                      float(lights[k, L_POS + 2]) - oz)
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        dx, dy, dz, tmax = dx / length, dy / length, dz / length, length * (1.0 - SHADOW_EPSILON)
    return not occluded(bvh[0], bvh[1], bvh[2], bvh[3], bvh[4], bvh[5], bvh[6], stack, ox, oy, oz, dx, dy, dz, tmax)


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _length(x, y, z, zero, one):
    """|(x, y, z)| without overflow or underflow of the squares (scaled by the largest component)."""
    big = max(abs(x), abs(y), abs(z))
    if not big > zero:
        return big  # 0 (or NaN)
    inv = one / big
    x, y, z = x * inv, y * inv, z * inv
    return big * math.sqrt(x * x + y * y + z * z)


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _illuminate(px, py, pz, n0, n1, n2, ngx, ngy, ngz, obj, materials, lights, ambient, eye, consts, bvh, use_bvh,
                stack, out, at):
    """The seed's model at point p with normal n (unnormalised) into the terms out[at:at + TERM_FIELDS].

    (ngx, ngy, ngz) is the geometric normal (shadow-ray offset); ``materials`` … ``use_bvh`` the uniforms as
    :func:`bind` unpacks them; ``materials[obj]`` the material row. Scalars, arrays and an offset, not array
    rows or tuples: a row view, or an array taken out of a tuple, per call costs reference counting on arrays
    the threads share.
    """
    zero, half, one, two = consts[0], consts[1], consts[2], consts[3]
    for q in range(3):
        out[at + T_AMBIENT + q] = materials[obj, M_KA + q] * ambient[q]
        out[at + T_DIFFUSE + q] = zero
        out[at + T_SPECULAR + q] = zero
    n_len = _length(n0, n1, n2, zero, one)
    if not n_len > zero:
        return
    nx, ny, nz = n0 / n_len, n1 / n_len, n2 / n_len
    vx, vy, vz = eye[0] - px, eye[1] - py, eye[2] - pz
    v_len = _length(vx, vy, vz, zero, one)
    vx, vy, vz = vx / v_len, vy / v_len, vz / v_len
    shininess = materials[obj, M_N]
    blinn = materials[obj, M_MODEL] == BLINN_PHONG
    for k in range(lights.shape[0]):
        kind = lights[k, L_KIND]
        if kind == DIRECTIONAL:
            lx, ly, lz = lights[k, L_AXIS], lights[k, L_AXIS + 1], lights[k, L_AXIS + 2]
            scale = one
        else:
            lx, ly, lz = lights[k, L_POS] - px, lights[k, L_POS + 1] - py, lights[k, L_POS + 2] - pz
            dist = _length(lx, ly, lz, zero, one)
            if not dist > zero:
                continue  # the point is at the light: no direction to it
            lx, ly, lz = lx / dist, ly / dist, lz / dist
            scale = one / (lights[k, L_ATTENUATION] + lights[k, L_ATTENUATION + 1] * dist
                           + lights[k, L_ATTENUATION + 2] * dist * dist)
            if kind == SPOT:
                # 1 − cosψ = |axis + L|²/2, ψ between the axis and the ray from the light (−L).
                ax, ay, az = lights[k, L_AXIS] + lx, lights[k, L_AXIS + 1] + ly, lights[k, L_AXIS + 2] + lz
                h = half * (ax * ax + ay * ay + az * az)
                if not h <= lights[k, L_CONE]:
                    continue
                exponent = lights[k, L_EXPONENT]
                if exponent > zero:
                    scale = scale * (math.exp(exponent * math.log1p(-h)) if h < one else zero)
        cos_theta = nx * lx + ny * ly + nz * lz
        if not cos_theta > zero:
            continue
        if use_bvh and lights[k, L_SHADOWS] > zero and not _visible(lights, k, px, py, pz, ngx, ngy, ngz, lx, ly,
                                                                        lz, bvh, stack, float(consts[4])):
            continue
        if blinn:
            # H = unit(L + V); |N − H|²/2 = 1 − cosβ without cancellation; no half vector where L = −V.
            hx, hy, hz = lx + vx, ly + vy, lz + vz
            h_len = _length(hx, hy, hz, zero, one)
            if h_len > zero:
                rx, ry, rz = nx - hx / h_len, ny - hy / h_len, nz - hz / h_len
            else:
                rx, ry, rz = two, zero, zero  # |N − H|²/2 >= 1: no specular
        else:
            # R − V with R = 2(N·L)N − L; |R − V|²/2 = 1 − cosα without cancellation.
            rx, ry, rz = (two * cos_theta * nx - lx - vx, two * cos_theta * ny - ly - vy,
                          two * cos_theta * nz - lz - vz)
        half_sq = half * (rx * rx + ry * ry + rz * rz)
        if half_sq < one:
            spec = math.exp(shininess * math.log1p(-half_sq)) if shininess > zero else one
        else:
            spec = zero
        for q in range(3):
            # coefficient·factor·Ip·att only where each is non-zero: a zero adds nothing, even where another
            # factor is inf (att at d -> 0; inf × 0 would be NaN).
            intensity = lights[k, L_INTENSITY + q]
            if not intensity > zero:
                continue
            diffuse = materials[obj, M_KD + q] * cos_theta
            if diffuse > zero:
                out[at + T_DIFFUSE + q] += diffuse * intensity * scale
            specular = materials[obj, M_KS + q] * spec
            if specular > zero:
                out[at + T_SPECULAR + q] += specular * intensity * scale


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def _shade_rows(start, stop, p, n, ng, obj, rows, uniforms, out, at_colour, at_terms, scratch):
    """The model at the points ``rows[start:stop]`` selects, into those rows of ``out``: the colour (ambient +
    diffuse + specular) at column ``at_colour`` and the terms at ``at_terms`` (-1: not written); ``scratch``:
    :func:`_point_scratch`."""
    stack, point, terms = scratch
    materials, lights, ambient, eye, consts, bvh, use_bvh = bind(uniforms)
    for k in range(start, stop):
        i = rows[k]
        for q in range(3):
            point[q], point[3 + q], point[6 + q] = p[i, q], n[i, q], ng[i, q]
        _illuminate(point[0], point[1], point[2], point[3], point[4], point[5], point[6], point[7], point[8],
                    obj[i], materials, lights, ambient, eye, consts, bvh, use_bvh, stack, terms, 0)
        if at_colour >= 0:
            for q in range(3):
                out[i, at_colour + q] = terms[T_AMBIENT + q] + terms[T_DIFFUSE + q] + terms[T_SPECULAR + q]
        if at_terms >= 0:
            for q in range(TERM_FIELDS):
                out[i, at_terms + q] = terms[q]


def _point_scratch(dtype) -> tuple[np.ndarray, ...]:
    """A chunk's scratch: the shadow rays' stack; p, n, ng cast to the model's ``dtype`` (rounded as astype
    rounds); the terms."""
    return np.empty(STACK_DEPTH, np.int64), np.empty(9, dtype), np.empty(TERM_FIELDS, dtype)


def _shade_into(out: np.ndarray, p_world, n_world, n_geometric, object_index, inputs: ShadingInputs, rows, *,
                at_colour: int, at_terms: int) -> None:
    as_float64 = functools.partial(np.ascontiguousarray, dtype=np.float64)
    if len(rows):
        threads.run(_shade_rows, len(rows), as_float64(p_world), as_float64(n_world), as_float64(n_geometric),
                    np.ascontiguousarray(object_index, dtype=np.int64), rows, _uniforms(inputs), out, at_colour,
                    at_terms, grain=_GRAIN, scratch=functools.partial(_point_scratch, out.dtype))


def shade_points(p_world: np.ndarray, n_world: np.ndarray, n_geometric: np.ndarray, object_index: np.ndarray,
                 inputs: ShadingInputs) -> np.ndarray:
    """The model's terms (N, TERM_FIELDS) at points (N, 3) with normals (N, 3) (normalised here) of objects (N,).

    ``n_geometric`` (N, 3) orients the shadow rays' offset off the surface.
    """
    out = np.empty((len(p_world), TERM_FIELDS), inputs.consts.dtype)
    _shade_into(out, p_world, n_world, n_geometric, object_index, inputs, np.arange(len(p_world)), at_colour=-1,
                at_terms=0)
    return out


_NO_BVH = (np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros((1, 3)),
           np.zeros((1, 3)), np.zeros((1, 3)))


def _bvh_arrays(bvh: BVH | None) -> tuple:
    return (bvh.box_min, bvh.box_max, bvh.first, bvh.count, bvh.v0, bvh.e1, bvh.e2) if bvh is not None else _NO_BVH


@dataclass(frozen=True)
class FragmentNeeds:
    """What a shader's fragment stage reads and writes, declared for the pipeline, which provides it.

    ``weights``: the sample's barycentric weights, to interpolate the vertex varyings with (flat shading has
    no vertex varyings); ``position``: the sample's world position; ``baked``: its outputs are varyings of the
    vertex stage, an output row (:mod:`harness.raster.layout`) then the normal, so that its colour is a lookup
    or an interpolation of them and its AOVs are those its varyings were built for; else it evaluates the
    model at every sample, all its terms.
    """

    weights: bool
    position: bool
    baked: bool


#: Each shader's declaration.
NEEDS = {FLAT: FragmentNeeds(weights=False, position=False, baked=True),
         GOURAUD: FragmentNeeds(weights=True, position=False, baked=True),
         PHONG: FragmentNeeds(weights=True, position=True, baked=False)}


@dataclass(frozen=True)
class ShaderProgram:
    """What the pipeline's fragment stage needs: which shader, its varyings and its uniforms.

    ``vertex_varyings`` (V, kv) are interpolated to each fragment with its barycentric weights;
    ``face_varyings`` (F, kf) are the fragment's face's row; ``uniforms`` are passed through untouched.
    Flat and Gouraud varyings hold the colour (RGB, the sum of the three terms) first, then the terms
    only with ``terms`` and the normal only with ``normals``: a fragment computes no output nobody reads.
    """

    shader: int
    vertex_varyings: np.ndarray
    face_varyings: np.ndarray
    uniforms: tuple
    terms: bool = True
    normals: bool = True

    @property
    def needs(self) -> FragmentNeeds:
        return NEEDS[self.shader]


def _uniforms(inputs: ShadingInputs) -> tuple:
    # Flat (not nested): numba's parallel loops cannot take nested tuples of arrays.
    return (inputs.materials, inputs.lights, inputs.ambient, inputs.eye, inputs.consts, *_bvh_arrays(inputs.bvh),
            np.array([inputs.bvh is not None]))


def _varyings(points, normals, objects, inputs: ShadingInputs, with_terms: bool, with_normals: bool,
              shade: np.ndarray | None) -> np.ndarray:
    """The model at ``points`` with ``normals`` as varyings: an output row (the colour, the terms summed as
    :func:`fragment` sums Phong's, then the terms where asked for), then the normal where asked for, in the
    inputs' dtype. Only the rows ``shade`` selects (all if None) are shaded; the others stay 0."""
    columns = (OUT_FIELDS if with_terms else O_TERMS) + 3 * with_normals
    out = np.zeros((len(points), columns), inputs.consts.dtype)
    rows = np.flatnonzero(shade) if shade is not None else np.arange(len(points))
    _shade_into(out, points, normals, normals, objects, inputs, rows, at_colour=O_RGB,
                at_terms=O_TERMS if with_terms else -1)
    if with_normals:
        out[:, columns - 3:] = normals
    return out


def flat_program(centroids: np.ndarray, face_normals: np.ndarray, face_object: np.ndarray, n_vertices: int,
                 inputs: ShadingInputs, *, terms: bool = True, normals: bool = True,
                 shade: np.ndarray | None = None) -> ShaderProgram:
    """Flat shading: the model once per face, at its centroid (F, 3) with its face normal (F, 3).

    Face varyings: the face's colour, its terms (``terms``) and its normal (the AOV normal, ``normals``);
    with ``shade`` (F,) bool only the faces it selects are shaded (those a frame sees).
    """
    dtype = inputs.consts.dtype
    return ShaderProgram(FLAT, np.zeros((n_vertices, 0), dtype),
                         _varyings(centroids, face_normals, face_object, inputs, terms, normals, shade),
                         _uniforms(inputs), terms, normals)


def gouraud_program(p_world: np.ndarray, n_world: np.ndarray, vertex_object: np.ndarray, n_faces: int,
                    inputs: ShadingInputs, *, terms: bool = True, normals: bool = True,
                    shade: np.ndarray | None = None) -> ShaderProgram:
    """Gouraud shading: the model once per vertex (V, 3) with its own normal (V, 3) and V.

    Vertex varyings (interpolated: the seed's scanline formulas): the colour, the terms (``terms``) and
    the normal (for the AOV, ``normals``); with ``shade`` (V,) bool only the vertices it selects are shaded.
    """
    dtype = inputs.consts.dtype
    return ShaderProgram(GOURAUD, _varyings(p_world, n_world, vertex_object, inputs, terms, normals, shade),
                         np.zeros((n_faces, 0), dtype), _uniforms(inputs), terms, normals)


def phong_program(n_world: np.ndarray, face_normals: np.ndarray, inputs: ShadingInputs) -> ShaderProgram:
    """Phong shading: vertex normals (V, 3) interpolated, the model per fragment.

    Face varyings: the geometric normal, which sets the side of the shadow rays' offset.
    """
    dtype = inputs.consts.dtype
    return ShaderProgram(PHONG, np.ascontiguousarray(n_world, dtype=dtype),
                         np.ascontiguousarray(face_normals, dtype=dtype), _uniforms(inputs))


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _unit_into(x, y, z, out):
    length = math.sqrt(x * x + y * y + z * z)
    if length > 0:
        x, y, z = x / length, y / length, z / length
    out[0], out[1], out[2] = x, y, z


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def bind(uniforms):
    """The uniforms as the model takes them (materials, lights, ambient, eye, consts, the BVH's arrays, whether
    there is a BVH), unpacked by the pipeline once per thread: taken out of the flat tuple per sample they
    would cost reference counting on arrays every thread shares."""
    materials, lights, ambient, eye, consts, b0, b1, b2, b3, b4, b5, b6, has_bvh = uniforms
    return materials, lights, ambient, eye, consts, (b0, b1, b2, b3, b4, b5, b6), has_bvh[0]


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def fragment(shader, vary, face_vary, face, p, obj, materials, lights, ambient, eye, consts, bvh, use_bvh, stack, out,
             normal, terms, normals):
    """The fragment stage of ``shader`` (FLAT, GOURAUD or PHONG) for one sample.

    ``vary``: its interpolated vertex varyings (flat: none; Gouraud: as many columns as the pipeline
    interpolated, the colour always); ``face_vary[face]``: its face's varyings; ``p``: world position;
    ``obj``: object index; ``materials`` … ``use_bvh``: :func:`bind`'s values (arrays, not a tuple: see
    :func:`_illuminate`). Writes the output row (:mod:`harness.raster.layout`)
    to ``out``: the colour, with ``terms`` the terms; with ``normals`` the unit shading normal to ``normal``.
    """
    if shader == FLAT:
        baked = OUT_FIELDS if terms else O_TERMS  # the output row's columns in the varyings; the normal follows
        for q in range(baked):
            out[q] = face_vary[face, q]
        if normals:
            for q in range(3):
                normal[q] = face_vary[face, baked + q]
    elif shader == GOURAUD:
        baked = OUT_FIELDS if terms else O_TERMS
        for q in range(baked):
            out[q] = vary[q]
        if normals:
            _unit_into(vary[baked], vary[baked + 1], vary[baked + 2], normal)
    else:
        # The model normalises the interpolated normal itself; the AOV's unit normal only where asked for.
        if normals:
            _unit_into(vary[0], vary[1], vary[2], normal)
        _illuminate(p[0], p[1], p[2], vary[0], vary[1], vary[2], face_vary[face, 0], face_vary[face, 1],
                    face_vary[face, 2], obj, materials, lights, ambient, eye, consts, bvh, use_bvh, stack, out, O_TERMS)
        for q in range(3):
            out[O_RGB + q] = out[O_TERMS + T_AMBIENT + q] + out[O_TERMS + T_DIFFUSE + q] + out[O_TERMS + T_SPECULAR + q]

