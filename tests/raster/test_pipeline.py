"""Scan conversion: the top-left fill rule, clipping, the depth test and bad geometry."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import example, given
from hypothesis import strategies as st
from raster_support import PLACEHOLDER

from harness.raster import clip, projection, ray_directions, render, scan
from harness.raster.render import SceneGeometry


def screen_triangles(p_screen) -> clip.RasterTriangles:
    """Raster triangles given directly in pixel coordinates (R, 3, 2), unclipped, at depth 1."""
    p_screen = np.asarray(p_screen, dtype=np.float64)
    n = len(p_screen)
    return clip.RasterTriangles(np.arange(n), p_screen, np.ones((n, 3)), np.full(n, -1), np.zeros((0, 3, 3)))


def sample_centres(width, height, ssaa):
    """Sample positions (rows, cols, 2) in pixels."""
    j, i = np.meshgrid((np.arange(height * ssaa) + 0.5) / ssaa, (np.arange(width * ssaa) + 0.5) / ssaa,
                       indexing="ij")
    return np.stack([i, j], axis=-1)


def lattice_triangles(x0, y0, dx, dy, nx, ny):
    """Two triangles per cell of an nx × ny lattice, diagonals alternating, vertices at the lattice points."""
    tris = []
    for a in range(nx):
        for b in range(ny):
            p00, p10 = (x0 + a * dx, y0 + b * dy), (x0 + (a + 1) * dx, y0 + b * dy)
            p01, p11 = (x0 + a * dx, y0 + (b + 1) * dy), (x0 + (a + 1) * dx, y0 + (b + 1) * dy)
            if (a + b) % 2:
                tris += [(p00, p10, p11), (p00, p11, p01)]
            else:
                tris += [(p00, p10, p01), (p10, p11, p01)]
    return tris


@pytest.mark.parametrize("ssaa", [1, 2, 3])
def test_lattice_with_edges_through_sample_centres_covers_each_sample_once(ssaa):
    # Vertices on sample centres: every horizontal and vertical edge, and many diagonals, pass through
    # samples. The union is the rectangle [x0, x1) × [y0, y1) by the top-left rule.
    x0, y0, dx, dy = 2.5, 1.5, 3.0, 2.0
    tris = lattice_triangles(x0, y0, dx, dy, 6, 5)
    vis = scan.rasterize(screen_triangles(tris), 24, 16, ssaa, count_fragments=True)
    s = sample_centres(24, 16, ssaa)
    inside = (s[..., 0] >= x0) & (s[..., 0] < x0 + 6 * dx) & (s[..., 1] >= y0) & (s[..., 1] < y0 + 5 * dy)
    np.testing.assert_array_equal(vis.fragment_count, inside.astype(np.int32))


def test_fan_around_a_vertex_on_a_pixel_centre_covers_it_once():
    centre = np.array([10.5, 8.5])
    ring = np.array([[16.5, 8.5], [14.5, 13.5], [9.5, 14.5], [4.5, 11.5], [3.5, 6.5], [7.5, 2.5], [13.5, 3.5]])
    tris = [(centre, ring[k], ring[(k + 1) % len(ring)]) for k in range(len(ring))]
    vis = scan.rasterize(screen_triangles(tris), 20, 16, 1, count_fragments=True)
    assert vis.fragment_count[8, 10] == 1
    assert vis.fragment_count.max() == 1
    # Every pixel centre strictly inside the ring polygon is covered.
    s = sample_centres(20, 16, 1)
    a, b = ring, np.roll(ring, -1, axis=0)
    cross = ((b[:, 0] - a[:, 0])[None, None] * (s[..., 1, None] - a[:, 1]) -
             (b[:, 1] - a[:, 1])[None, None] * (s[..., 0, None] - a[:, 0]))
    strictly_inside = (cross > 0).all(axis=-1) | (cross < 0).all(axis=-1)
    assert (vis.fragment_count[strictly_inside] == 1).all()


def _covered_by_every_sample_test(tri, width, height, ssaa):
    """Samples inside raster triangle 0 by the fill rule, each tested (no bounding box, no row narrowing)."""
    e0, e1, e2 = scan.triangle_edges(tri, 0)
    s = sample_centres(width, height, ssaa)
    inside = np.ones(s.shape[:2], bool)
    for e in (e0, e1, e2):
        value = e[4] * (e[2] * (s[..., 1] - e[1]) - e[3] * (s[..., 0] - e[0]))  # edge_value, vectorised
        inside &= (value > 0) | ((value == 0) & e[5])
    return inside


_coordinate = st.floats(-3.0, 19.0, allow_nan=False).map(lambda v: round(v * 4) / 4)  # often on sample centres


@given(st.lists(st.tuples(_coordinate, _coordinate), min_size=3, max_size=3), st.sampled_from([1, 2]))
@example([(0.5, 0.5), (15.5, 0.5 + 1e-12), (8.0, 15.0)], 1)  # a nearly horizontal edge: a huge slope
@example([(0.25, 3.0), (15.75, 3.5), (15.75, 3.75)], 2)  # a sliver a fraction of a sample tall
def test_row_narrowing_skips_no_sample_inside(vertices, ssaa):
    tri = np.array([vertices], dtype=np.float64)
    if clip.area2(*tri[0].ravel()) == 0.0:
        return  # zero-area triangles are dropped before scan conversion
    count = scan.rasterize(screen_triangles(tri), 16, 16, ssaa, count_fragments=True).fragment_count
    np.testing.assert_array_equal(count, _covered_by_every_sample_test(tri, 16, 16, ssaa).astype(np.int32))


def test_both_windings_cover_the_same_samples():
    tri = np.array([[[1.2, 1.7], [15.3, 4.1], [6.6, 13.9]]])
    forward = scan.rasterize(screen_triangles(tri), 16, 16, 2, count_fragments=True).fragment_count
    backward = scan.rasterize(screen_triangles(tri[:, ::-1]), 16, 16, 2, count_fragments=True).fragment_count
    assert forward.sum() > 0
    np.testing.assert_array_equal(forward, backward)


@pytest.mark.parametrize("ssaa", [1, 2])
def test_finely_tessellated_rectangle_filling_the_view_covers_every_sample_once(make_scene, ssaa):
    scene = make_scene('[[objects]]\nshape = "rectangle"\nmaterial = "m"\nnormal = [0.1, 0.2, 1.0]\n'
                       "size = [20.0, 20.0]\ntessellation = 24", origin=(0.3, -0.2, 4.0), up=(0.3, 1.0, 0.0),
                       width=40, height=28)
    geometry = SceneGeometry.from_scene(scene)
    p_clip = clip.transform_vertices(geometry.p_world, projection(scene.camera).world_to_clip)
    raster = clip.clip_triangles(p_clip, geometry.faces, 40, 28)
    vis = scan.rasterize(raster, 40, 28, ssaa, count_fragments=True)
    np.testing.assert_array_equal(vis.fragment_count, 1)


# ---------------------------------------------------------------------------------------------------------
# Near-plane clipping: a floor that runs under and behind the camera

FLOOR = '[[objects]]\nshape = "rectangle"\nmaterial = "m"\nsize = [12.0, 12.0]\ntessellation = 5\n'


@pytest.mark.parametrize("near", [0.01, 1.5])
def test_clipped_floor_shows_exactly_the_ray_hits_beyond_the_near_plane(make_scene, near):
    # The camera stands over the floor (y = 0, |x|, |z| <= 6) at z = 2: part of the floor is behind it,
    # and with near = 1.5 the near plane also cuts the floor in view.
    scene = make_scene(FLOOR, origin=(0.4, 1.0, 2.0), target=(0.0, 0.2, -3.0), fov=70.0, width=48, height=36,
                       near=near)
    camera = scene.camera
    proj = projection(camera)
    d = ray_directions(camera)
    t = -proj.origin[1] / d[..., 1]
    hit = proj.origin + t[..., None] * d
    z_camera = t * (d @ proj.forward)
    expected = (t > 0) & (np.abs(hit[..., 0]) <= 6) & (np.abs(hit[..., 2]) <= 6) & (z_camera >= near)
    # Pixels whose hit lies within 1e-9 of the floor's border or of the near plane may go either way.
    borderline = (np.abs(np.abs(hit[..., 0]) - 6) < 1e-9) | (np.abs(np.abs(hit[..., 2]) - 6) < 1e-9) | \
        (np.abs(z_camera - near) < 1e-9)
    result = render(scene, shading="phong", dtype="float64")
    covered = result.aovs["object_id"] == 1
    assert not np.any((covered != expected) & ~borderline)
    assert covered.sum() > 0.2 * covered.size
    geometry = SceneGeometry.from_scene(scene)
    p_clip = clip.transform_vertices(geometry.p_world, proj.world_to_clip)
    assert (clip.clip_triangles(p_clip, geometry.faces, 48, 36).bary_index >= 0).any()  # clipping happened
    # Perspective-correct positions on clipped pieces are the ray hits (float32 AOV of values ~5).
    np.testing.assert_allclose(result.aovs["position"][covered], hit[covered], rtol=0, atol=2e-6)


# ---------------------------------------------------------------------------------------------------------
# Depth test


def test_nearer_triangle_wins_whatever_the_order(make_scene, triangle_mesh):
    scene = make_scene(PLACEHOLDER * 2)
    big = np.array([[-3.0, -3.0, 0.0], [3.0, -3.0, 0.0], [0.0, 3.0, 0.0]])
    near, far = triangle_mesh([big + [0, 0, 1.0]]), triangle_mesh([big])
    for meshes, nearer_id in (([near, far], 1), ([far, near], 2)):
        ids = render(scene, shading="flat", meshes=meshes).aovs["object_id"]
        assert set(np.unique(ids)) == {0, nearer_id}


def test_coplanar_duplicates_go_to_the_first_listed(make_scene, triangle_mesh):
    scene = make_scene(PLACEHOLDER * 2)
    tri = triangle_mesh([[[-3.0, -3.0, 0.0], [3.0, -3.0, 0.0], [0.0, 3.0, 0.0]]])
    ids = render(scene, shading="flat", meshes=[tri, tri]).aovs["object_id"]
    assert set(np.unique(ids)) == {0, 1}


# ---------------------------------------------------------------------------------------------------------
# Bad geometry


@pytest.mark.parametrize("case", ["behind_camera", "zero_area", "nan_vertex", "vertex_at_the_eye"])
def test_unusable_triangles_draw_nothing(make_scene, triangle_mesh, case):
    triangles = {
        "behind_camera": [[-1.0, -1.0, 6.0], [1.0, -1.0, 6.0], [0.0, 1.0, 6.0]],  # camera at z = 5 looks to -z
        "zero_area": [[-1.0, 0.0, 0.0], [0.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
        "nan_vertex": [[-1.0, -1.0, 0.0], [1.0, -1.0, 0.0], [np.nan, 1.0, 0.0]],
        "vertex_at_the_eye": [[0.0, 0.0, 5.0], [0.0, 0.0, 5.0], [0.0, 0.0, 5.0]],
    }
    p = np.array([triangles[case]])
    mesh = triangle_mesh(p, n_world=np.tile([0.0, 0.0, 1.0], (1, 3, 1)))
    result = render(make_scene(PLACEHOLDER), meshes=[mesh])
    assert not result.aovs["coverage"].any()
    assert np.isfinite(result.rgb).all()


@pytest.mark.parametrize("scale", [1e8, 1e30, 1e200])
def test_huge_triangle_around_the_view_covers_the_whole_image(make_scene, triangle_mesh, scale):
    p = np.array([[[-scale, -scale, 0.0], [scale, -scale, 0.0], [0.0, scale, 0.0]]])
    mesh = triangle_mesh(p, n_world=np.tile([0.0, 0.0, 1.0], (1, 3, 1)))
    result = render(make_scene(PLACEHOLDER), meshes=[mesh])
    np.testing.assert_array_equal(result.aovs["coverage"], 1.0)
    np.testing.assert_allclose(result.aovs["depth"], 5.0, rtol=1e-6)


def test_triangle_reaching_far_behind_the_camera_shows_its_part_in_front(make_scene, triangle_mesh):
    # A long strip at y ≈ −0.5 from z = 0 to a vertex 10⁷ behind the camera (which sits at z = 5): the
    # near plane cuts it; what remains must be exactly the pixels whose rays hit the triangle.
    p = np.array([[-2.0, -0.5, 0.0], [2.0, -0.5, 0.0], [0.0, 0.0, 1e7]])
    scene = make_scene(PLACEHOLDER)
    result = render(scene, meshes=[triangle_mesh(p[None])])
    d = ray_directions(scene.camera)
    o = np.asarray(scene.camera.origin)
    e1, e2 = p[1] - p[0], p[2] - p[0]
    pvec = np.cross(d, e2)
    inv = 1.0 / (pvec @ e1)
    u = (pvec @ (o - p[0])) * inv
    qvec = np.cross(o - p[0], e1)
    v = (d @ qvec) * inv
    t = (qvec @ e2) * inv
    hit = (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    borderline = np.minimum.reduce([np.abs(u), np.abs(v), np.abs(1 - u - v)]) < 1e-9
    covered = result.aovs["coverage"] > 0
    assert covered.sum() > 0.1 * covered.size
    assert not np.any((covered != hit) & ~borderline)
