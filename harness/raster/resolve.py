"""The fragment stage and the resolve: the visibility buffer's samples shaded and box-filtered to pixels.

Deferred shading: only the visible samples are shaded. For each, the barycentric weights in its original face
(screen-space-linear or perspective-correct), its perspective-correct world position and the shader's
interpolated varyings go to the fragment shader (:func:`harness.raster.shaders.fragment`, opaque here); the
results are box-filtered to pixels, and the per-pixel AOVs are taken from a representative sample. What to
compute is decided by the caller (:func:`harness.raster.pipeline.shade_pixels`, from the shader's declaration
and the AOVs asked for); the kernels read its flags. A colour-only frame of a shader whose outputs are baked
varyings runs :func:`resolve_colours`, the same arithmetic without the AOVs and the model.

The kernels take the arrays in tuples: ``triangles`` is :meth:`harness.raster.clip.RasterTriangles.arrays`,
``mesh`` (faces, p_world, face_object), ``varyings`` (vertex varyings, face varyings) and ``images`` the
outputs in the order ``("rgb", *RASTER_AOVS)``.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from harness import kernel_cache
from harness.raster.layout import (
    O_RGB,
    O_TERMS,
    OUT_FIELDS,
    T_AMBIENT,
    T_DIFFUSE,
    T_SPECULAR,
    W_COVERAGE,
    W_DEPTH,
    W_NORMAL,
    W_OBJECT,
    W_POSITION,
    W_TERMS,
)
from harness.raster.scan import edge_value, triangle_edges
from harness.raster.shaders import bind, fragment
from harness.raster.shadows import STACK_DEPTH

kernel_cache.ensure_fresh()  # before this module's kernels load numba's cache (see harness.kernel_cache)


def colour_scratch(dtype) -> tuple[np.ndarray, ...]:
    """:func:`resolve_colours`' scratch for a chunk: weights, sum and sample colour, in the varyings' ``dtype`` (so
    rounded as :func:`resolve_samples` rounds them)."""
    return np.empty(3, dtype), np.empty(3, dtype), np.empty(3, dtype)


def sample_scratch(dtype, n_vary: int, ssaa: int) -> tuple[np.ndarray, ...]:
    """:func:`resolve_samples`' scratch for a chunk, as its loop names them: weights, vary, p, out, nrm, acc,
    labels and the shadow rays' stack."""
    return (np.empty(3, dtype), np.empty(n_vary, dtype), np.zeros(3, dtype), np.empty(OUT_FIELDS, dtype),
            np.empty(3, dtype), np.empty(OUT_FIELDS, dtype), np.empty(ssaa * ssaa, np.int64),
            np.empty(STACK_DEPTH, np.int64))


def centre_order(ssaa: int) -> np.ndarray:
    """Local sample indices of a pixel sorted by distance to the pixel centre (ties: row-major order)."""
    offsets = np.arange(ssaa) + 0.5 - ssaa / 2
    y, x = np.meshgrid(offsets, offsets, indexing="ij")
    return np.argsort((x * x + y * y).ravel(), kind="stable").astype(np.int64)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _edges(xy, r):
    """:func:`~harness.raster.scan.triangle_edges` for :func:`resolve_samples`, compiled here once and called,
    not inlined: numba inlines at the level of its own IR, and inlined there, per dtype, it cost seconds of
    compiling (a first render with AOVs compiles that kernel); the colour-only kernel inlines it."""
    return triangle_edges(xy, r)


@nb.njit(cache=True, error_model="numpy", _nrt=False)
def _edge_values(e0, e1, e2, sx, sy):
    """The three edges' functions at (sx, sy) (:func:`~harness.raster.scan.edge_value`) for
    :func:`resolve_samples`, called, not inlined: numba inlines at the level of its own IR, and inlined there,
    per dtype, they cost seconds of compiling (a first render with AOVs compiles that kernel); the colour-only
    kernel inlines them."""
    return edge_value(e0, sx, sy), edge_value(e1, sx, sy), edge_value(e2, sx, sy)


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _representative(labels, order):
    """Local sample standing for the pixel in the AOVs, −1 for background (see :func:`resolve_samples`)."""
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


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _face_weights(v0, v1, v2, iw, r, bary_index, bary, perspective, need_perspective):
    """Barycentric weights of a sample in the original face of raster triangle r, from its edges' functions
    there (v0, v1, v2): (w0, w1, w2) to interpolate the varyings with (perspective-correct with ``perspective``,
    else linear in screen space), (p0, p1, p2) perspective-correct and the depth z = W, the latter two only with
    ``need_perspective`` (else the screen-space weights and 0; ``perspective`` implies it)."""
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


@nb.njit(cache=True, error_model="numpy", inline="always", _nrt=False)
def _interpolate_into(out, weights, vertex_vary, a, b, c, n):
    """out[:n] = the first n vertex varyings of vertices a, b, c, weighted in the varyings' dtype."""
    for q in range(n):
        out[q] = weights[0] * vertex_vary[a, q] + weights[1] * vertex_vary[b, q] + weights[2] * vertex_vary[c, q]


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def resolve_colours(start, stop, raster_id, triangles, faces, varyings, ssaa, perspective, interpolate, rgb,
                    scratch):
    """The colour alone, for the shaders whose outputs are baked varyings: a lookup of the face's (flat) or an
    interpolation of the vertices' colour (``interpolate``, Gouraud). :func:`resolve_samples` without the AOVs,
    the model and their bookkeeping, whose code (compiled in, if never run) costs that kernel registers at
    every sample. The same operations in the same order, so the same bits. Pixel rows start … stop − 1;
    ``scratch``: :func:`colour_scratch`."""
    xy, iw, face_of, bary_index, bary = triangles
    vertex_vary, face_vary = varyings
    weights, acc, out = scratch
    width = rgb.shape[1]
    inv_k = 1.0 / ssaa
    inv_kk = 1.0 / (ssaa * ssaa)
    for prow in range(start, stop):
        last = -1
        e0, e1, e2 = triangle_edges(xy, 0)
        for px in range(width):
            first = True
            for srow in range(prow * ssaa, prow * ssaa + ssaa):
                for scol in range(px * ssaa, px * ssaa + ssaa):
                    r = raster_id[srow, scol]
                    if r < 0:
                        continue
                    f = face_of[r]
                    if not interpolate:
                        for q in range(3):
                            out[q] = face_vary[f, O_RGB + q]
                    else:
                        if r != last:
                            e0, e1, e2 = triangle_edges(xy, r)
                            last = r
                        sx, sy = (scol + 0.5) * inv_k, (srow + 0.5) * inv_k
                        # The edges inlined here (the colour-only frames): called, as in resolve_samples,
                        # they cost a sixth of Gouraud's fragment stage.
                        weights[0], weights[1], weights[2], _, _, _, _ = _face_weights(
                            edge_value(e0, sx, sy), edge_value(e1, sx, sy), edge_value(e2, sx, sy), iw, r,
                            bary_index, bary, perspective, perspective)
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


@nb.njit(cache=True, error_model="numpy", nogil=True, _nrt=False)
def resolve_samples(start, stop, raster_id, triangles, mesh, varyings, shader, uniforms, needs, wants, ssaa,
                    perspective, order, images, scratch):
    """Every visible sample shaded by :func:`harness.raster.shaders.fragment`, box-filtered to pixels, with the
    AOVs ``wants`` flags (:mod:`harness.raster.layout`) from each pixel's representative sample, for pixel rows
    start … stop − 1.

    ``needs`` = (weights, position): whether the shader reads the sample's barycentric weights and world
    position (its declaration); ``scratch``: :func:`sample_scratch`. The samples' colours, and their terms where
    asked for, are averaged (a shader that computes the terms anyway has summed them into the colour).
    """
    xy, iw, face_of, bary_index, bary = triangles
    faces, p_world, face_object = mesh
    vertex_vary, face_vary = varyings
    rgb, ambient, diffuse, specular, depth, position, normal, object_id, coverage = images
    width = rgb.shape[1]
    kk = ssaa * ssaa
    inv_k = 1.0 / ssaa
    inv_kk = 1.0 / kk
    n_vary = vertex_vary.shape[1]
    w_terms, w_normal, w_depth, w_position = wants[W_TERMS], wants[W_NORMAL], wants[W_DEPTH], wants[W_POSITION]
    w_object, w_coverage = wants[W_OBJECT], wants[W_COVERAGE]
    # The representative sample matters only to the AOVs it gives; a shader without weights needs none unless
    # an AOV is interpolated, and no position unless it reads it or it is asked for.
    w_sample = w_normal or w_depth or w_position or w_object
    need_weights = needs[0] or w_depth or w_position
    need_position = needs[1] or w_position
    # Perspective-correct weights (and the depth, a by-product) only where they are read.
    need_perspective = perspective or need_position or w_depth
    n_out = OUT_FIELDS if w_terms else O_TERMS
    weights, vary, p, out, nrm, acc, labels, stack = scratch
    # The uniforms, unpacked once per chunk (``ambient`` is the ambient AOV here).
    materials, lights, ambient_light, eye, consts, bvh, use_bvh = bind(uniforms)
    for prow in range(start, stop):
        last = -1
        e0, e1, e2 = _edges(xy, 0)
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
                            e0, e1, e2 = _edges(xy, r)
                            last = r
                        sx, sy = (scol + 0.5) * inv_k, (srow + 0.5) * inv_k
                        v0, v1, v2 = _edge_values(e0, e1, e2, sx, sy)
                        weights[0], weights[1], weights[2], p0, p1, p2, z = _face_weights(
                            v0, v1, v2, iw, r, bary_index, bary, perspective, need_perspective)
                        a, bb, c = faces[f, 0], faces[f, 1], faces[f, 2]
                        if need_position:
                            for q in range(3):
                                p[q] = p0 * p_world[a, q] + p1 * p_world[bb, q] + p2 * p_world[c, q]
                        _interpolate_into(vary, weights, vertex_vary, a, bb, c, n_vary)
                    fragment(shader, vary, face_vary, f, p, face_object[f], materials, lights, ambient_light, eye,
                             consts, bvh, use_bvh, stack, out, nrm, w_terms, w_normal)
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
                rgb[prow, px, q] = acc[O_RGB + q] * inv_kk
            if w_terms:
                for q in range(3):
                    ambient[prow, px, q] = acc[O_TERMS + T_AMBIENT + q] * inv_kk
                    diffuse[prow, px, q] = acc[O_TERMS + T_DIFFUSE + q] * inv_kk
                    specular[prow, px, q] = acc[O_TERMS + T_SPECULAR + q] * inv_kk
            if w_coverage:
                coverage[prow, px] = covered * inv_kk
