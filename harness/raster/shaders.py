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

:func:`_illuminate` restates :func:`harness.shading.phong.shade` line for line (cosθ <= 0: no light;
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

from harness.raster.shadows import BVH, STACK_DEPTH, occluded
from harness.registry import cone_edge, kernel_for, specular_model
from harness.scene import model as m
from harness.shading.visibility import RAY_EPSILON, SHADOW_EPSILON

_POINT, _SPOT, _DIRECTIONAL = 0, 1, 2
# Light row: kind, shadows, position (3), unit axis (spot) or unit direction to the light (directional) (3),
# intensity (3), attenuation c0 c1 c2, 1 − cos(cutoff) (harness.shading.phong.cone_edge), cone exponent.
# (1 − cos(cutoff), not cos(cutoff): in float32 cos(0.01°) rounds to 1, 1 − cos keeps full precision.)
_LIGHT_FIELDS = 16
_CHUNK = 1024  # points per parallel chunk (one BVH traversal stack per chunk)
#: Shader ids of :func:`fragment`.
FLAT, GOURAUD, PHONG = 0, 1, 2
#: The specular models the shaders have a kernel for, by their code in the material row (the registry's).
PHONG_MODEL, BLINN_PHONG = specular_model("phong").code, specular_model("blinn-phong").code
_MODEL_CODES = {"phong": PHONG_MODEL, "blinn-phong": BLINN_PHONG}
_MATERIAL_FIELDS = 11


@dataclass(frozen=True)
class ShadingInputs:
    """The scene's lighting in kernel form, in one dtype.

    ``materials`` (O, 11): ka, kd, ks (RGB each), n and the specular model (:data:`BLINN_PHONG` or
    :data:`PHONG_MODEL`, the model's code in :mod:`harness.registry`) of each object's material;
    ``lights`` (L, 16);
    ``ambient`` (3,); ``eye`` (3,); ``consts`` = (0, ½, 1, 2); ``bvh`` for lights with shadows (None when
    no light casts shadows).
    """

    materials: np.ndarray
    lights: np.ndarray
    ambient: np.ndarray
    eye: np.ndarray
    consts: np.ndarray
    bvh: BVH | None


def _light_direction(light: m.Light, index: int) -> np.ndarray:
    length = float(np.linalg.norm(light.direction))
    if not (math.isfinite(length) and length > 0):
        raise ValueError(f"lights[{index}].direction: must be a non-zero finite vector (it has no direction), "
                         f"got {tuple(light.direction)}")
    return np.asarray(light.direction, dtype=np.float64) / length


def pack_lights(lights: tuple[m.Light, ...], dtype) -> np.ndarray:
    """The lights as (L, 16) rows of ``dtype`` (layout in the module source).

    Raises ``ValueError`` naming the light for a zero or non-finite direction (the scene loader rejects
    those; scenes built in code may not).
    """
    rows = np.zeros((len(lights), _LIGHT_FIELDS))
    for index, (row, light) in enumerate(zip(rows, lights, strict=True)):
        row[1] = float(light.shadows)
        row[8:11] = light.intensity
        if isinstance(light, m.DirectionalLight):
            row[0] = _DIRECTIONAL
            row[5:8] = -_light_direction(light, index)
            continue
        row[0] = _SPOT if isinstance(light, m.SpotLight) else _POINT
        row[2:5] = light.position
        row[11:14] = light.attenuation
        if isinstance(light, m.SpotLight):
            row[5:8] = _light_direction(light, index)
            row[14] = cone_edge(light.cutoff)
            row[15] = light.exponent
    return rows.astype(dtype)


def shading_inputs(scene: m.Scene, dtype, bvh: BVH | None) -> ShadingInputs:
    """Materials (per object, in ``scene.objects`` order), lights, ambient and eye of ``scene`` in ``dtype``."""
    materials = np.array([[*mat.ka, *mat.kd, *mat.ks, mat.n, kernel_for("the rasterizer", _MODEL_CODES, mat.model)]
                          for mat in map(scene.material_of, scene.objects)], dtype=dtype).reshape(-1, _MATERIAL_FIELDS)
    return ShadingInputs(materials, pack_lights(scene.lights, dtype), np.asarray(scene.ambient, dtype=dtype),
                         np.asarray(scene.camera.origin, dtype=dtype), np.array([0.0, 0.5, 1.0, 2.0], dtype=dtype),
                         bvh)


@nb.njit(cache=True)
def _visible(lights, k, px, py, pz, ngx, ngy, ngz, lx, ly, lz, bvh, stack):
    """Mitsuba's shadow ray from p (offset along the geometric normal ng) towards light k."""
    px, py, pz = float(px), float(py), float(pz)
    ngx, ngy, ngz, lx, ly, lz = float(ngx), float(ngy), float(ngz), float(lx), float(ly), float(lz)
    mag = (1.0 + max(abs(px), abs(py), abs(pz))) * RAY_EPSILON
    if ngx * lx + ngy * ly + ngz * lz < 0:
        mag = -mag
    ox, oy, oz = px + mag * ngx, py + mag * ngy, pz + mag * ngz
    if lights[k, 0] == _DIRECTIONAL:
        dx, dy, dz, tmax = lx, ly, lz, np.inf
    else:
        dx, dy, dz = float(lights[k, 2]) - ox, float(lights[k, 3]) - oy, float(lights[k, 4]) - oz
        length = math.sqrt(dx * dx + dy * dy + dz * dz)
        dx, dy, dz, tmax = dx / length, dy / length, dz / length, length * (1.0 - SHADOW_EPSILON)
    return not occluded(bvh[0], bvh[1], bvh[2], bvh[3], bvh[4], bvh[5], bvh[6], stack, ox, oy, oz, dx, dy, dz, tmax)


@nb.njit(cache=True, inline="always")
def _length(x, y, z, zero, one):
    """|(x, y, z)| without overflow or underflow of the squares (scaled by the largest component)."""
    big = max(abs(x), abs(y), abs(z))
    if not big > zero:
        return big  # 0 (or NaN)
    inv = one / big
    x, y, z = x * inv, y * inv, z * inv
    return big * math.sqrt(x * x + y * y + z * z)


@nb.njit(cache=True, inline="always")
def _illuminate(px, py, pz, n0, n1, n2, ngx, ngy, ngz, materials, obj, lights, ambient, eye, consts, bvh, use_bvh,
                stack, out, at):
    """The seed's model at point p with normal n (unnormalised) into out[at:at + 9]: ambient, diffuse,
    specular.

    (ngx, ngy, ngz) is the geometric normal (shadow-ray offset); ``materials[obj]`` the material row. Scalars
    and an offset, not array rows: a row view per call costs reference counting on arrays the threads share.
    """
    zero, half, one, two = consts[0], consts[1], consts[2], consts[3]
    for q in range(3):
        out[at + q] = materials[obj, q] * ambient[q]
        out[at + 3 + q] = zero
        out[at + 6 + q] = zero
    n_len = _length(n0, n1, n2, zero, one)
    if not n_len > zero:
        return
    nx, ny, nz = n0 / n_len, n1 / n_len, n2 / n_len
    vx, vy, vz = eye[0] - px, eye[1] - py, eye[2] - pz
    v_len = _length(vx, vy, vz, zero, one)
    vx, vy, vz = vx / v_len, vy / v_len, vz / v_len
    shininess = materials[obj, 9]
    blinn = materials[obj, 10] == BLINN_PHONG
    for k in range(lights.shape[0]):
        kind = lights[k, 0]
        if kind == _DIRECTIONAL:
            lx, ly, lz = lights[k, 5], lights[k, 6], lights[k, 7]
            scale = one
        else:
            lx, ly, lz = lights[k, 2] - px, lights[k, 3] - py, lights[k, 4] - pz
            dist = _length(lx, ly, lz, zero, one)
            if not dist > zero:
                continue  # the point is at the light: no direction to it
            lx, ly, lz = lx / dist, ly / dist, lz / dist
            scale = one / (lights[k, 11] + lights[k, 12] * dist + lights[k, 13] * dist * dist)
            if kind == _SPOT:
                # 1 − cosψ = |axis + L|²/2, ψ between the axis and the ray from the light (−L).
                ax, ay, az = lights[k, 5] + lx, lights[k, 6] + ly, lights[k, 7] + lz
                h = half * (ax * ax + ay * ay + az * az)
                if not h <= lights[k, 14]:
                    continue
                exponent = lights[k, 15]
                if exponent > zero:
                    scale = scale * (math.exp(exponent * math.log1p(-h)) if h < one else zero)
        cos_theta = nx * lx + ny * ly + nz * lz
        if not cos_theta > zero:
            continue
        if use_bvh and lights[k, 1] > zero and not _visible(lights, k, px, py, pz, ngx, ngy, ngz, lx, ly, lz, bvh,
                                                                   stack):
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
            intensity = lights[k, 8 + q]
            if not intensity > zero:
                continue
            diffuse = materials[obj, 3 + q] * cos_theta
            if diffuse > zero:
                out[at + 3 + q] += diffuse * intensity * scale
            specular = materials[obj, 6 + q] * spec
            if specular > zero:
                out[at + 6 + q] += specular * intensity * scale


@nb.njit(cache=True, parallel=True)
def _shade_rows(p, n, ng, obj, rows, materials, lights, ambient, eye, consts, bvh, use_bvh, out, at_colour, at_terms):
    """The model at the points ``rows`` selects, into those rows of ``out``: the colour (ambient + diffuse +
    specular) at column ``at_colour`` and the 9 terms at ``at_terms`` (-1: not written)."""
    count = rows.shape[0]
    for chunk in nb.prange((count + _CHUNK - 1) // _CHUNK):
        stack = np.empty(STACK_DEPTH, np.int64)
        point = np.empty(9, out.dtype)  # p, n, ng cast to the model's dtype (rounded as astype rounds)
        terms = np.empty(9, out.dtype)
        for k in range(chunk * _CHUNK, min(count, (chunk + 1) * _CHUNK)):
            i = rows[k]
            for q in range(3):
                point[q], point[3 + q], point[6 + q] = p[i, q], n[i, q], ng[i, q]
            _illuminate(point[0], point[1], point[2], point[3], point[4], point[5], point[6], point[7], point[8],
                        materials, obj[i], lights, ambient, eye, consts, bvh, use_bvh, stack, terms, 0)
            if at_colour >= 0:
                for q in range(3):
                    out[i, at_colour + q] = terms[q] + terms[3 + q] + terms[6 + q]
            if at_terms >= 0:
                for q in range(9):
                    out[i, at_terms + q] = terms[q]


def _shade_into(out: np.ndarray, p_world, n_world, n_geometric, object_index, inputs: ShadingInputs, rows, *,
                at_colour: int, at_terms: int) -> None:
    as_float64 = functools.partial(np.ascontiguousarray, dtype=np.float64)
    if len(rows):
        _shade_rows(as_float64(p_world), as_float64(n_world), as_float64(n_geometric),
                    np.ascontiguousarray(object_index, dtype=np.int64), rows, inputs.materials, inputs.lights,
                    inputs.ambient, inputs.eye, inputs.consts, _bvh_arrays(inputs.bvh), inputs.bvh is not None, out,
                    at_colour, at_terms)


def shade_points(p_world: np.ndarray, n_world: np.ndarray, n_geometric: np.ndarray, object_index: np.ndarray,
                 inputs: ShadingInputs) -> np.ndarray:
    """The model's terms (N, 9) at points (N, 3) with normals (N, 3) (normalised here) of objects (N,).

    ``n_geometric`` (N, 3) orients the shadow rays' offset off the surface.
    """
    out = np.empty((len(p_world), 9), inputs.consts.dtype)
    _shade_into(out, p_world, n_world, n_geometric, object_index, inputs, np.arange(len(p_world)), at_colour=-1,
                at_terms=0)
    return out


_NO_BVH = (np.zeros((1, 3)), np.zeros((1, 3)), np.zeros(1, np.int64), np.zeros(1, np.int64), np.zeros((1, 3)),
           np.zeros((1, 3)), np.zeros((1, 3)))


def _bvh_arrays(bvh: BVH | None) -> tuple:
    return (bvh.box_min, bvh.box_max, bvh.first, bvh.count, bvh.v0, bvh.e1, bvh.e2) if bvh is not None else _NO_BVH


@dataclass(frozen=True)
class ShaderProgram:
    """What the pipeline's fragment stage needs: which shader, its varyings and its uniforms.

    ``vertex_varyings`` (V, kv) are interpolated to each fragment with its barycentric weights;
    ``face_varyings`` (F, kf) are the fragment's face's row; ``uniforms`` are passed through untouched.
    Flat and Gouraud varyings hold the colour (RGB, the sum of the three terms) first, then the 9 terms
    only with ``terms`` and the normal only with ``normals``: a fragment computes no output nobody reads.
    """

    shader: int
    vertex_varyings: np.ndarray
    face_varyings: np.ndarray
    uniforms: tuple
    terms: bool = True
    normals: bool = True


def _uniforms(inputs: ShadingInputs) -> tuple:
    # Flat (not nested): numba's parallel loops cannot take nested tuples of arrays.
    return (inputs.materials, inputs.lights, inputs.ambient, inputs.eye, inputs.consts, *_bvh_arrays(inputs.bvh),
            np.array([inputs.bvh is not None]))


def _varyings(points, normals, objects, inputs: ShadingInputs, with_terms: bool, with_normals: bool,
              shade: np.ndarray | None) -> np.ndarray:
    """The model at ``points`` with ``normals`` as varyings: the colour (the terms summed as :func:`fragment`
    sums Phong's, ambient + diffuse + specular), then the 9 terms and the normal where asked for, in the
    inputs' dtype. Only the rows ``shade`` selects (all if None) are shaded; the others stay 0."""
    columns = 3 + 9 * with_terms + 3 * with_normals
    out = np.zeros((len(points), columns), inputs.consts.dtype)
    rows = np.flatnonzero(shade) if shade is not None else np.arange(len(points))
    _shade_into(out, points, normals, normals, objects, inputs, rows, at_colour=0, at_terms=3 if with_terms else -1)
    if with_normals:
        out[:, columns - 3:] = normals
    return out


def flat_program(centroids: np.ndarray, face_normals: np.ndarray, face_object: np.ndarray, n_vertices: int,
                 inputs: ShadingInputs, *, terms: bool = True, normals: bool = True,
                 shade: np.ndarray | None = None) -> ShaderProgram:
    """Flat shading: the model once per face, at its centroid (F, 3) with its face normal (F, 3).

    Face varyings: the face's colour, its 9 terms (``terms``) and its normal (the AOV normal, ``normals``);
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

    Vertex varyings (interpolated: the seed's scanline formulas): the colour, the 9 terms (``terms``) and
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


@nb.njit(cache=True)
def _unit_into(x, y, z, out):
    length = math.sqrt(x * x + y * y + z * z)
    if length > 0:
        x, y, z = x / length, y / length, z / length
    out[0], out[1], out[2] = x, y, z


@nb.njit(cache=True, inline="always")
def bind(uniforms):
    """The uniforms as :func:`fragment` takes them (``*bind(uniforms)``), unpacked by the pipeline once per
    thread: taken out of the tuple per sample they would cost reference counting on arrays every thread
    shares."""
    bvh = (uniforms[5], uniforms[6], uniforms[7], uniforms[8], uniforms[9], uniforms[10], uniforms[11])
    return uniforms[0], uniforms[1], uniforms[2], uniforms[3], uniforms[4], bvh, uniforms[12][0]


@nb.njit(cache=True, inline="always")
def fragment(shader, vary, face_vary, face, p, obj, u0, u1, u2, u3, u4, u5, u6, stack, out, normal, terms, normals):
    """The fragment stage of ``shader`` (FLAT, GOURAUD or PHONG) for one sample.

    ``vary``: its interpolated vertex varyings (flat: none; Gouraud: as many columns as the pipeline
    interpolated, the colour always); ``face_vary[face]``: its face's varyings; ``p``: world position;
    ``obj``: object index; ``u0 … u6``: :func:`bind`'s values. Writes the colour to ``out[0:3]``, with
    ``terms`` the 9 terms to ``out[3:12]``, and with ``normals`` the unit shading normal to ``normal``.
    """
    if shader == FLAT:
        for q in range(12 if terms else 3):
            out[q] = face_vary[face, q]
        if normals:
            at = 12 if terms else 3
            for q in range(3):
                normal[q] = face_vary[face, at + q]
    elif shader == GOURAUD:
        for q in range(12 if terms else 3):
            out[q] = vary[q]
        if normals:
            at = 12 if terms else 3
            _unit_into(vary[at], vary[at + 1], vary[at + 2], normal)
    else:
        _unit_into(vary[0], vary[1], vary[2], normal)
        _illuminate(p[0], p[1], p[2], normal[0], normal[1], normal[2], face_vary[face, 0], face_vary[face, 1],
                    face_vary[face, 2], u0, obj, u1, u2, u3, u4, u5, u6, stack, out, 3)
        for q in range(3):
            out[q] = out[3 + q] + out[6 + q] + out[9 + q]

