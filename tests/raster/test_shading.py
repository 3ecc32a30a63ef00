"""Flat, Gouraud and Phong shading against independent evaluations of the seed's formulas.

Every comparison with the float64 oracle uses the error model (:mod:`harness.shading.error_model`): the oracle's
terms at the points each method shades lie in intervals that any correct float32 or float64 evaluation must hit,
and an interpolation with non-negative weights keeps a value between the interpolations of the intervals' ends.
"""

from __future__ import annotations

import numpy as np
import pytest
from raster_support import PLACEHOLDER

from harness.raster import projection, ray_directions, render
from harness.registry import specular_models
from harness.scene import loads
from harness.shading import error_model as E
from harness.shading.visibility import uncertain_visibility

LIGHTS = """
[[lights]]
type = "point"
position = [-2.0, 2.5, 4.0]
intensity = 30.0
attenuation = [0.5, 0.2, 1.0]
[[lights]]
type = "spot"
position = [1.5, 1.0, 3.0]
direction = [-0.4, -0.3, -1.0]
cutoff = 20.0
exponent = 3.0
intensity = 8.0
[[lights]]
type = "directional"
direction = [0.3, -0.5, -1.0]
intensity = 0.4
"""

#: The kernel's precision at points it is given (vertices, centroids) per dtype.
PRECISIONS = {"float32": E.RASTER_FLOAT32, "float64": E.RASTER_FLOAT64}
#: Interpolating vertex values with barycentric weights: the weights (float64 edge functions) and the weighted sum
#: in the varyings' dtype (three products, two sums), then the float32 output: a few u of the largest vertex value.
INTERPOLATION_ULPS = 8.0
U32 = E.UNIT_ROUNDOFF["float32"]


def _terms(result):
    return np.stack([result.aovs["ambient"], result.aovs["diffuse"], result.aovs["specular"]])


def _oracle_terms(terms):
    return np.stack([terms.ambient, terms.diffuse, terms.specular])


def point_bounds(scene, p, normals, dtype, object_index=None) -> E.TermBounds:
    """The error model at points (N, 3) the kernel shades itself, as (3 terms, N, RGB) arrays' bounds."""
    object_index = np.zeros(len(p), np.int64) if object_index is None else object_index
    return E.term_bounds(scene, p, normals, object_index, PRECISIONS[dtype])


def assert_between(actual, low, high, slack=0.0):
    """``low - slack <= actual <= high + slack`` elementwise, with the worst offender in the message."""
    below, above = low - slack - actual, actual - high - slack
    worst = np.maximum(below, above)
    assert (worst <= 0).all(), f"{(worst > 0).sum()} values outside; worst by {worst.max():.3g}"


def assert_in_render_bounds(scene, result, dtype, visibility=None):
    """Every pixel's terms in the error model's interval at the render's own AOVs."""
    a = result.aovs
    ids = np.rint(a["object_id"]).astype(np.int64)
    covered = ids > 0
    bounds = E.term_bounds(scene, a["position"][covered], a["normal"][covered], ids[covered] - 1,
                           E.render_precision("raster", dtype), visibility=visibility)
    terms = _terms(result)[:, covered].transpose(1, 0, 2)
    assert_between(terms, bounds.low, bounds.high)
    return bounds


# ---------------------------------------------------------------------------------------------------------
# Gouraud: the seed's scanline formulas, written out independently


def scanline_intensity(xy, intensity, xp, ys):
    """The seed's Gouraud interpolation at pixel (xp, ys) of a triangle with screen vertices ``xy`` (3, 2).

    Vertices sorted by y (1 on top); the scanline meets the long edge 1–3 at b and edge 1–2 (above
    vertex 2) or 2–3 (below) at a:
    Ia = I1 − (I1 − I2)(y1 − ys)/(y1 − y2), Ib = I1 − (I1 − I3)(y1 − ys)/(y1 − y3),
    Ip = Ib − (Ib − Ia)(xb − xp)/(xb − xa).
    """
    (x1, y1), (x2, y2), (x3, y3) = (xy[k] for k in np.argsort(xy[:, 1], kind="stable"))
    i1, i2, i3 = (intensity[k] for k in np.argsort(xy[:, 1], kind="stable"))

    def on_edge(xa_, ya_, ia_, xb_, yb_, ib_):
        f = (ya_ - ys) / (ya_ - yb_)
        return xa_ - (xa_ - xb_) * f, ia_ - (ia_ - ib_) * f

    xb, ib = on_edge(x1, y1, i1, x3, y3, i3)
    xa, ia = on_edge(x1, y1, i1, x2, y2, i2) if ys < y2 else on_edge(x2, y2, i2, x3, y3, i3)
    return ib - (ib - ia) * (xb - xp) / (xb - xa)


TRIANGLES = {
    "general": [[-1.2, -0.8, 0.0], [1.3, -0.3, 0.0], [0.1, 0.9, 0.0]],
    "flat_top": [[-1.2, 0.7, 0.0], [1.1, 0.7, 0.0], [0.2, -0.9, 0.0]],
    "flat_bottom": [[-1.0, -0.7, 0.0], [1.2, -0.7, 0.0], [-0.3, 0.8, 0.0]],
    "sliver": [[-1.5, -0.6, 0.0], [1.5, -0.45, 0.0], [1.4, -0.38, 0.0]],
    "slanted_in_depth": [[-1.0, -0.8, -1.5], [1.2, -0.6, 0.8], [0.0, 0.9, -0.4]],
}
VERTEX_NORMALS = [[-0.3, -0.2, 1.0], [0.4, -0.1, 1.0], [0.0, 0.5, 0.8]]


def _single_triangle(make_scene, triangle_mesh, name):
    scene = make_scene(PLACEHOLDER + LIGHTS)
    p = np.array(TRIANGLES[name])
    mesh = triangle_mesh(p[None], n_world=np.array(VERTEX_NORMALS)[None])
    return scene, p, mesh


@pytest.mark.parametrize("dtype", PRECISIONS)
@pytest.mark.parametrize("name", TRIANGLES)
def test_gouraud_is_the_seeds_scanline_interpolation(make_scene, triangle_mesh, name, dtype):
    """Each pixel between the scanline interpolations of its vertices' intervals (the weights are >= 0)."""
    scene, p, mesh = _single_triangle(make_scene, triangle_mesh, name)
    result = render(scene, shading="gouraud", dtype=dtype, meshes=[mesh])
    vertex = point_bounds(scene, p.astype(dtype).astype(np.float64), mesh.n_world, dtype)  # (3 vertices, terms, RGB)
    xy = projection(scene.camera).world_to_screen(p)
    covered = np.argwhere(result.aovs["coverage"] > 0)
    assert len(covered) >= 10

    def scanline(values):
        return np.array([[scanline_intensity(xy, values[:, t], col + 0.5, row + 0.5) for t in range(3)]
                         for row, col in covered])

    actual = _terms(result)[:, covered[:, 0], covered[:, 1]].transpose(1, 0, 2)
    low, high = scanline(vertex.low), scanline(vertex.high)
    assert_between(actual, low, high, INTERPOLATION_ULPS * E.UNIT_ROUNDOFF[dtype] * vertex.high.max(axis=0)
                   + U32 * high)
    assert np.abs(actual - scanline(vertex.value)).max() > 0 or dtype == "float64"  # not trivially equal


def _ray_barycentrics(scene, p):
    """World-space barycentric coordinates (H, W, 3) of each pixel ray's hit on the triangle's plane."""
    d = ray_directions(scene.camera)
    o = np.asarray(scene.camera.origin)
    e1, e2 = p[1] - p[0], p[2] - p[0]
    pvec = np.cross(d, e2)
    inv = 1.0 / (pvec @ e1)
    u = (pvec @ (o - p[0])) * inv
    v = (d @ np.cross(o - p[0], e1)) * inv
    return np.stack([1 - u - v, u, v], axis=-1)


@pytest.mark.parametrize("name", ["general", "slanted_in_depth"])
def test_perspective_gouraud_is_linear_in_world_space(make_scene, triangle_mesh, name):
    scene, p, mesh = _single_triangle(make_scene, triangle_mesh, name)
    result = render(scene, shading="gouraud", interp="perspective", dtype="float64", meshes=[mesh])
    vertex = point_bounds(scene, p, mesh.n_world, "float64")
    beta = _ray_barycentrics(scene, p)
    covered = result.aovs["coverage"] > 0
    low, high = (np.einsum("hwv,vtc->thwc", beta, v)[:, covered] for v in (vertex.low, vertex.high))
    slack = INTERPOLATION_ULPS * E.UNIT_ROUNDOFF["float64"] * vertex.high.max(axis=0)[:, None] + U32 * high
    assert_between(_terms(result)[:, covered], low, high, slack)


def test_screen_and_perspective_gouraud_differ_on_a_slanted_triangle(make_scene, triangle_mesh):
    scene, _, mesh = _single_triangle(make_scene, triangle_mesh, "slanted_in_depth")
    screen = render(scene, shading="gouraud", meshes=[mesh]).rgb
    perspective = render(scene, shading="gouraud", interp="perspective", meshes=[mesh]).rgb
    assert np.abs(screen - perspective).max() > 1e-3


# ---------------------------------------------------------------------------------------------------------
# Flat: one value per polygon, the model at its centroid with its face normal

# A pyramid (apex towards the camera) with smooth vertex normals, listed once counter-clockwise and once
# clockwise: the face normal must follow the vertex normals either way.
APEX, BASE = [0.0, 0.0, 1.0], [[-1.3, -1.0, 0.0], [1.2, -1.1, 0.0], [1.0, 1.2, 0.0], [-1.1, 0.9, 0.0]]


@pytest.mark.parametrize("winding", ["ccw", "cw"])
def test_flat_gives_every_pixel_of_a_face_the_model_at_its_centroid(make_scene, triangle_mesh, winding):
    scene = make_scene(PLACEHOLDER + LIGHTS)
    base = np.array(BASE)
    faces = np.array([[base[k], base[(k + 1) % 4], APEX] for k in range(4)])
    outward = np.cross(faces[:, 1] - faces[:, 0], faces[:, 2] - faces[:, 0])
    outward /= np.linalg.norm(outward, axis=1, keepdims=True)
    # Vertex normals: each base vertex averages its two faces, the apex points at the camera.
    smooth = np.stack([outward + np.roll(outward, 1, axis=0), outward + np.roll(outward, -1, axis=0),
                       np.tile([0.0, 0.0, 1.0], (4, 1))], axis=1)
    if winding == "cw":
        faces, smooth = faces[:, ::-1], smooth[:, ::-1]
    result = render(scene, shading="flat", meshes=[triangle_mesh(faces, n_world=smooth)])
    centroids = faces.mean(axis=1).astype(np.float32).astype(np.float64)  # what the float32 kernel shades
    expected = point_bounds(scene, centroids, outward, "float32")
    normal = result.aovs["normal"]
    covered = result.aovs["coverage"] > 0
    face_of_pixel = np.argmax(normal[covered] @ outward.T, axis=1)
    np.testing.assert_allclose(normal[covered], outward[face_of_pixel], atol=1e-7)  # float32 unit vectors
    terms = _terms(result)[:, covered]
    for f in range(4):
        mine = terms[:, face_of_pixel == f]
        assert mine.shape[1] > 10
        assert (mine == mine[:, :1]).all()  # one value per polygon, bit for bit
        assert_between(mine[:, 0], expected.low[f], expected.high[f])


# ---------------------------------------------------------------------------------------------------------
# Phong: the model at every pixel's interpolated normal and true position


def small(scenes_dir, name, width=64, height=48):
    text = (scenes_dir / f"{name}.toml").read_text()
    return loads(text.replace("width = 160", f"width = {width}").replace("height = 120", f"height = {height}"),
                 scenes_dir / f"{name}.toml")


@pytest.mark.parametrize("specular_model", specular_models())
@pytest.mark.parametrize("interp", ["screen", "perspective"])
@pytest.mark.parametrize("dtype", PRECISIONS)
@pytest.mark.parametrize("name", ["example", "spot_floor", "specular_sphere", "lowpoly_sphere"])
def test_phong_is_the_model_at_each_pixels_normal_and_position(scenes_dir, name, dtype, interp, specular_model):
    """The oracle sees the float32 AOVs, not the float64 values shaded: the model counts that as input error.
    Both specular models (the seed's R·V and Blinn-Phong's N·H)."""
    scene = small(scenes_dir, name).with_specular_model(specular_model)
    result = render(scene, shading="phong", dtype=dtype, interp=interp)
    assert (result.aovs["object_id"] > 0).mean() > 0.1
    assert_in_render_bounds(scene, result, dtype)


def test_phong_position_is_on_the_pixel_ray_and_depth_along_the_axis(scenes_dir):
    scene = small(scenes_dir, "example")
    a = render(scene, dtype="float64").aovs
    proj = projection(scene.camera)
    covered = a["object_id"] > 0
    to_point = a["position"][covered] - proj.origin
    rays = ray_directions(scene.camera)[covered]
    along = np.einsum("ij,ij->i", to_point, rays)
    # float32 AOVs of values ~6: a few 1e-7 relative
    np.testing.assert_allclose(to_point, along[:, None] * rays, atol=5e-6)
    np.testing.assert_allclose(a["depth"][covered], to_point @ proj.forward, rtol=1e-6)


def test_phong_normal_is_the_renormalised_interpolated_vertex_normal(scenes_dir):
    scene = small(scenes_dir, "lowpoly_sphere")
    a = render(scene).aovs
    covered = a["object_id"] > 0
    np.testing.assert_allclose(np.linalg.norm(a["normal"][covered], axis=1), 1.0, atol=1e-6)
    # On a coarse sphere the interpolated normal is not the face normal: smooth shading is happening.
    flat = render(scene, shading="flat").aovs["normal"]
    assert np.abs(a["normal"][covered] - flat[covered]).max() > 0.05


# ---------------------------------------------------------------------------------------------------------
# Shadows: ray casts against the scene's triangles


SHADOW_SCENE = """
[[objects]]
shape = "rectangle"
material = "m"
center = [0.0, -1.0, 0.0]
size = [6.0, 6.0]
tessellation = 2
[[objects]]
shape = "sphere"
material = "m"
center = [0.0, 0.0, 0.0]
radius = 0.7
tessellation = 16
[[lights]]
type = "point"
position = [1.5, 3.0, 1.0]
intensity = 12.0
attenuation = [0.0, 0.0, 1.0]
shadows = true
[[lights]]
type = "directional"
direction = [-0.8, -1.0, 0.3]
intensity = 0.5
shadows = true
"""


@pytest.mark.parametrize("shading", ["phong", "gouraud", "flat"])
def test_shadowed_floor_pixels_are_those_whose_light_is_blocked(make_scene, shading):
    """Phong: every pixel in the error model's interval with the oracle's own shadow rays against the same
    triangles (independent of the rasterizer's BVH), uncertain only where a ray grazes an occluder."""
    scene = make_scene(SHADOW_SCENE, origin=(0.0, 2.5, 5.0), width=64, height=48)
    result = render(scene, shading=shading, dtype="float64")
    a = result.aovs
    ids = np.rint(a["object_id"]).astype(np.int64)
    floor = ids == 1
    unshadowed = E.term_bounds(scene, a["position"][floor], a["normal"][floor], ids[floor] - 1,
                               E.render_precision("raster", "float64"))
    in_shadow = (_terms(result)[1][floor] < unshadowed.low[:, 1]).any(axis=-1)
    if shading != "phong":
        assert in_shadow.sum() > 20  # flat and Gouraud shadow whole faces or blend vertex shadows
        return
    assert in_shadow.sum() > 50
    bounds = assert_in_render_bounds(scene, result, "float64", uncertain_visibility(scene, geometry="mesh"))
    assert bounds.threshold.mean() < 0.02  # the shadow rays' uncertainty does not swallow the shadows


# ---------------------------------------------------------------------------------------------------------
# Supersampling and precision


@pytest.mark.parametrize("shading", ["phong", "flat"])
def test_ssaa_is_the_box_average_of_a_k_times_finer_render(scenes_dir, shading):
    k = 3
    coarse_scene, fine_scene = small(scenes_dir, "example", 32, 24), small(scenes_dir, "example", 96, 72)
    coarse = render(coarse_scene, shading=shading, ssaa=k)
    fine = render(fine_scene, shading=shading)
    blocks = fine.rgb.reshape(24, k, 32, k, 3).mean(axis=(1, 3))
    np.testing.assert_allclose(coarse.rgb, blocks, rtol=0, atol=1e-6 * fine.rgb.max())
    np.testing.assert_allclose(coarse.aovs["coverage"],
                               fine.aovs["coverage"].reshape(24, k, 32, k).mean(axis=(1, 3)), atol=1e-7)


def test_ssaa_object_id_is_the_majority_of_its_samples_ties_to_the_centre(scenes_dir):
    from harness.raster.resolve import centre_order

    k = 2  # even: no centre sample, ties between 2 + 2 samples happen on every silhouette
    coarse = render(small(scenes_dir, "example", 32, 24), ssaa=k).aovs
    fine = render(small(scenes_dir, "example", 64, 48)).aovs
    ids = fine["object_id"].reshape(24, k, 32, k).transpose(0, 2, 1, 3).reshape(24, 32, k * k)
    positions = fine["position"].reshape(24, k, 32, k, 3).transpose(0, 2, 1, 3, 4).reshape(24, 32, k * k, 3)
    order = centre_order(k)
    for row in range(24):
        for col in range(32):
            samples = ids[row, col]
            counts = {v: int((samples == v).sum()) for v in samples}
            best = max(counts.values())
            chosen = next(s for s in order if counts[samples[s]] == best)
            assert coarse["object_id"][row, col] == samples[chosen]
            if samples[chosen] > 0:
                np.testing.assert_allclose(coarse["position"][row, col], positions[row, col, chosen], atol=1e-6)


def test_float32_and_float64_renders_agree_to_float32_precision(scenes_dir):
    """The float32 render lies in the float32 intervals at the float64 render's AOVs, widened by how far its own
    float32 positions and normals may lie from those (the rounding of each, twice)."""
    scene = small(scenes_dir, "example")
    single, double = render(scene), render(scene, dtype="float64")
    ids = np.rint(double.aovs["object_id"]).astype(np.int64)
    covered = (ids > 0) & (ids == np.rint(single.aovs["object_id"]))
    model = E.Precision("float32", position_error=2 * U32, normal_error=2 * U32)
    bounds = E.term_bounds(scene, double.aovs["position"][covered], double.aovs["normal"][covered],
                           ids[covered] - 1, model)
    assert_between(_terms(single)[:, covered].transpose(1, 0, 2), bounds.low, bounds.high)
    assert not np.array_equal(single.rgb, double.rgb)


def test_the_readmes_screen_against_perspective_range_is_what_the_canonical_scenes_show(scenes_dir):
    """Max |screen − perspective| of Phong shading over each canonical scene's peak: the smallest and the largest
    of the scenes where they differ at all, as the README states them."""
    from readme_support import assert_near, stated

    from harness.scene import load_scene
    from harness.scene.catalog import CANONICAL_SCENES

    differences = []
    for name in CANONICAL_SCENES:
        scene = load_scene(scenes_dir / f"{name}.toml")
        screen = render(scene).rgb
        perspective = render(scene, interp="perspective").rgb
        differences.append(float(np.abs(screen - perspective).max() / perspective.max()))
    differing = [d for d in differences if d > 0]
    low, high = stated(r"of Phong shading differ by ([\d.e-]+) … ([\d.e-]+) of the peak on the canonical scenes")
    assert_near(float(low), min(differing))
    assert_near(float(high), max(differing))
