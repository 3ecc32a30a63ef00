"""The Utah teapot: Newell's data, the Bezier evaluator, and the welded, outward-facing triangle mesh."""

from __future__ import annotations

import hashlib
from math import comb

import numpy as np
import pytest
import trimesh
from numpy.testing import assert_allclose, assert_array_equal
from scipy.sparse import coo_array
from scipy.sparse.csgraph import connected_components
from scipy.spatial import cKDTree

from harness.scene.teapot import (
    MIN_TESSELLATION,
    NEWELL_CONTROL_POINTS_Z_UP,
    NEWELL_PATCHES_ONE_BASED,
    PATCH_PARTS,
    WELD_TOLERANCE,
    _weld,
    bezier_patch_points,
    teapot_mesh,
    teapot_patch_control_points,
)

# Coordinates that the data and a proper rotation give exactly (0, 3.15, 1.4, ...) are compared to 1e-12:
# far above float rounding of numbers of order 1, far below any feature of the teapot.
EXACT = 1e-12


def _face_cross(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.cross(b - a, c - a)


def _area(vertices: np.ndarray, faces: np.ndarray) -> float:
    return 0.5 * float(np.linalg.norm(_face_cross(vertices, faces), axis=1).sum())


def _signed_volume(vertices: np.ndarray, faces: np.ndarray) -> float:
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


def _undirected_edges(faces: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each distinct undirected edge (sorted vertex pair) and how many faces border it."""
    edges = np.sort(np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]]), axis=1)
    return np.unique(edges, axis=0, return_counts=True)


def _boundary_loops(faces: np.ndarray, vertex_count: int) -> list[np.ndarray]:
    """The boundary edges (bordered by one face), grouped into connected loops: (edges, 2) per loop."""
    edges, counts = _undirected_edges(faces)
    boundary = edges[counts == 1]
    graph = coo_array((np.ones(len(boundary)), (boundary[:, 0], boundary[:, 1])), shape=(vertex_count,) * 2)
    _, label = connected_components(graph, directed=False)
    return [boundary[label[boundary[:, 0]] == loop] for loop in np.unique(label[boundary[:, 0]])]


def _winding_numbers(queries: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Generalised winding number (Jacobson et al. 2013): total signed solid angle of the faces / 4 pi.

    1 inside and 0 outside a closed outward-wound surface, and close to that where the surface has small
    holes. Solid angle of a triangle by Van Oosterom & Strackee (1983).
    """
    a, b, c = (vertices[faces[:, k]][None, :, :] - queries[:, None, :] for k in range(3))
    la, lb, lc = (np.linalg.norm(x, axis=-1) for x in (a, b, c))
    numerator = np.einsum("qfk,qfk->qf", a, np.cross(b, c))
    denominator = (la * lb * lc + np.einsum("qfk,qfk->qf", a, b) * lc
                   + np.einsum("qfk,qfk->qf", a, c) * lb + np.einsum("qfk,qfk->qf", b, c) * la)
    return 2.0 * np.arctan2(numerator, denominator).sum(axis=1) / (4.0 * np.pi)


def _bernstein(degree: int, t: np.ndarray) -> np.ndarray:
    return np.stack([comb(degree, i) * t**i * (1.0 - t) ** (degree - i) for i in range(degree + 1)], axis=-1)


def _surface_area_by_quadrature(patches: np.ndarray, order: int) -> float:
    """Sum over patches of the integral of |dP/du x dP/dv| by ``order``-point Gauss-Legendre in u and v.

    The derivatives are the degree-3 Bezier derivative rule: dP/du = 3 sum_ij (K[i+1,j] - K[i,j]) B2_i B3_j.
    """
    nodes, weights = np.polynomial.legendre.leggauss(order)
    t, w = (nodes + 1.0) / 2.0, weights / 2.0
    b2, b3 = _bernstein(2, t), _bernstein(3, t)
    total = 0.0
    for k in patches:
        du = 3.0 * np.einsum("ui,vj,ijx->uvx", b2, b3, k[1:] - k[:-1])
        dv = 3.0 * np.einsum("ui,vj,ijx->uvx", b3, b2, k[:, 1:] - k[:, :-1])
        total += float(np.einsum("u,v,uv->", w, w, np.linalg.norm(np.cross(du, dv), axis=-1)))
    return total


# --- the data ---------------------------------------------------------------------------------------------


def test_data_has_32_patches_of_16_indices_into_306_control_points():
    assert len(NEWELL_CONTROL_POINTS_Z_UP) == 306
    assert all(len(point) == 3 for point in NEWELL_CONTROL_POINTS_Z_UP)
    assert len(NEWELL_PATCHES_ONE_BASED) == 32
    indices = np.asarray(NEWELL_PATCHES_ONE_BASED)
    assert indices.shape == (32, 16)
    assert indices.min() == 1 and indices.max() == 306


def test_patch_parts_partition_the_32_patches_as_rim_body_handle_spout_lid_bottom():
    assert list(PATCH_PARTS) == ["rim", "body", "handle", "spout", "lid", "bottom"]
    assert [len(r) for r in PATCH_PARTS.values()] == [4, 8, 4, 4, 8, 4]
    assert [i for r in PATCH_PARTS.values() for i in r] == list(range(32))


def test_control_points_are_the_published_ones_turned_z_up_to_y_up():
    published = np.asarray(NEWELL_CONTROL_POINTS_Z_UP)[np.asarray(NEWELL_PATCHES_ONE_BASED) - 1]
    turned = teapot_patch_control_points().reshape(32, 16, 3)
    assert_array_equal(turned[..., 0], published[..., 0])
    assert_array_equal(turned[..., 1], published[..., 2])
    assert_array_equal(turned[..., 2], -published[..., 1])


def test_without_bottom_the_last_four_patches_are_left_out():
    assert_array_equal(teapot_patch_control_points(bottom=False), teapot_patch_control_points()[:28])


# --- the Bezier evaluator ---------------------------------------------------------------------------------


@pytest.mark.parametrize("patch", range(32))
def test_patch_corners_interpolate_their_corner_control_points(patch):
    # Exact: at t = 0 and t = 1 the Bernstein basis is exactly (1, 0, 0, 0) and (0, 0, 0, 1).
    control = teapot_patch_control_points()[patch]
    corners = bezier_patch_points(control, [0.0, 1.0], [0.0, 1.0])
    assert_array_equal(corners, control[np.ix_([0, 3], [0, 3])])


def test_patch_with_evenly_spaced_affine_control_points_is_that_affine_map():
    # Linear precision of the Bernstein basis: sum_i B_i(t) i / 3 = t, so K_ij = o + (i/3) a + (j/3) b
    # evaluates to o + u a + v b.
    origin, a, b = np.array([0.5, -1.0, 2.0]), np.array([3.0, 0.3, -0.6]), np.array([-0.9, 2.1, 0.4])
    i, j = np.meshgrid(np.arange(4) / 3.0, np.arange(4) / 3.0, indexing="ij")
    control = origin + i[..., None] * a + j[..., None] * b
    u, v = np.array([0.0, 0.2, 0.5, 0.9]), np.array([0.1, 0.75, 1.0])
    expected = origin + u[:, None, None] * a + v[None, :, None] * b
    assert_allclose(bezier_patch_points(control, u, v), expected, rtol=0, atol=EXACT)


def test_patch_points_take_scalar_parameters():
    control = teapot_patch_control_points()[5]
    assert bezier_patch_points(control, 0.25, 0.5).shape == (1, 1, 3)


@pytest.mark.parametrize(("control", "u", "v", "name"), [
    (np.zeros((4, 3, 3)), 0.5, 0.5, "patch_control_points"),
    (np.full((4, 4, 3), np.nan), 0.5, 0.5, "patch_control_points"),
    (np.zeros((4, 4, 3)), [0.5, 1.5], 0.5, "u"),
    (np.zeros((4, 4, 3)), 0.5, [[0.5]], "v"),
])
def test_bezier_patch_points_rejects_bad_input_naming_it(control, u, v, name):
    with pytest.raises(ValueError, match=f"^{name}:"):
        bezier_patch_points(control, u, v)


# --- the mesh: frame, counts, welding ---------------------------------------------------------------------


def test_teapot_stands_on_y_zero_with_the_lid_tip_at_y_3_15_on_the_axis():
    vertices, _ = teapot_mesh(8)
    lid_tip = vertices[np.argmax(vertices[:, 1])]
    assert_allclose(vertices[:, 1].min(), 0.0, atol=EXACT)
    assert_allclose(lid_tip, [0.0, 3.15, 0.0], atol=EXACT)


def test_spout_points_to_plus_x_and_handle_to_minus_x():
    control = teapot_patch_control_points()
    assert np.all(control[PATCH_PARTS["spout"]][..., 0] > 0)
    assert np.all(control[PATCH_PARTS["handle"]][..., 0] < 0)


def test_body_bounding_box_is_centred_on_the_y_axis():
    t = np.linspace(0.0, 1.0, 17)
    body = np.concatenate([bezier_patch_points(k, t, t).reshape(-1, 3)
                           for k in teapot_patch_control_points()[PATCH_PARTS["body"]]])
    centre = (body.min(axis=0) + body.max(axis=0)) / 2.0
    assert_allclose(centre[[0, 2]], [0.0, 0.0], atol=EXACT)


@pytest.mark.parametrize("bottom", [True, False])
@pytest.mark.parametrize("tessellation", [2, 3, 8, 16])
def test_face_count_is_two_per_cell_less_one_per_cell_on_a_collapsed_patch_edge(tessellation, bottom):
    control = teapot_patch_control_points(bottom=bottom)
    sides = [control[:, 0], control[:, -1], control[:, :, 0], control[:, :, -1]]  # (P, 4, 3) each
    collapsed_sides = sum(int(np.all(side == side[:, :1], axis=(1, 2)).sum()) for side in sides)
    # The lid's four patches meet at its tip, the bottom's four at its centre.
    assert collapsed_sides == (8 if bottom else 4)
    _, faces = teapot_mesh(tessellation, bottom=bottom)
    n = tessellation
    assert len(faces) == 2 * n * n * len(control) - n * collapsed_sides


def test_vertex_count_grows_with_tessellation():
    counts = [len(teapot_mesh(n)[0]) for n in (2, 3, 4, 8, 16)]
    assert counts == sorted(set(counts))


def test_output_dtypes_and_shapes():
    vertices, faces = teapot_mesh(4)
    assert vertices.dtype == np.float64 and vertices.ndim == 2 and vertices.shape[1] == 3
    assert faces.dtype == np.int64 and faces.ndim == 2 and faces.shape[1] == 3


def test_welding_leaves_no_two_vertices_within_the_weld_tolerance():
    vertices, _ = teapot_mesh(16)
    distance, _ = cKDTree(vertices).query(vertices, k=2)
    assert distance[:, 1].min() > WELD_TOLERANCE


def test_every_vertex_is_used_by_a_face():
    vertices, faces = teapot_mesh(8)
    assert_array_equal(np.unique(faces), np.arange(len(vertices)))


@pytest.mark.parametrize("bottom", [True, False])
@pytest.mark.parametrize("tessellation", [MIN_TESSELLATION, 5, 8, 16])
def test_no_face_has_zero_area(tessellation, bottom):
    # Relative to the face's longest edge squared, so that the test means "not a sliver", not "large";
    # the smallest ratio measured is 0.057 (tessellations 8 and 16, on the rim's lip, whose cells are long
    # around the rim and short across it).
    vertices, faces = teapot_mesh(tessellation, bottom=bottom)
    twice_area = np.linalg.norm(_face_cross(vertices, faces), axis=1)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    longest_edge = np.max([np.linalg.norm(b - a, axis=1), np.linalg.norm(c - b, axis=1),
                           np.linalg.norm(a - c, axis=1)], axis=0)
    assert np.min(twice_area / longest_edge**2) > 0.01


# --- the mesh: topology and orientation -------------------------------------------------------------------


@pytest.mark.parametrize("tessellation", [MIN_TESSELLATION, 8])
def test_every_edge_borders_one_or_two_faces_wound_consistently(tessellation):
    vertices, faces = teapot_mesh(tessellation)
    _, counts = _undirected_edges(faces)
    assert counts.max() == 2
    assert trimesh.Trimesh(vertices, faces, process=False).is_winding_consistent


@pytest.mark.parametrize("tessellation", [MIN_TESSELLATION, 5, 8])
def test_open_boundary_is_lid_gap_and_spout_and_handle_ends(tessellation):
    # The rim's inner lip and the lid's edge (4 patch sides each), the spout's base and tip, the handle's
    # two ends (2 patch sides each): 16 n boundary edges. Everything else is welded shut.
    vertices, faces = teapot_mesh(tessellation)
    loops = _boundary_loops(faces, len(vertices))
    n = tessellation
    assert sorted(len(loop) for loop in loops) == [2 * n] * 4 + [4 * n] * 2
    assert sum(len(loop) for loop in loops) == 16 * n


@pytest.mark.parametrize("tessellation", [MIN_TESSELLATION, 8])
def test_without_bottom_the_body_is_also_open_at_its_lowest_ring(tessellation):
    vertices, faces = teapot_mesh(tessellation, bottom=False)
    loops = _boundary_loops(faces, len(vertices))
    n = tessellation
    assert sorted(len(loop) for loop in loops) == [2 * n] * 4 + [4 * n] * 3
    lowest = min(loops, key=lambda loop: vertices[loop, 1].max())
    ring_height = teapot_patch_control_points()[PATCH_PARTS["body"][-1], -1, 0, 1]
    assert_allclose(vertices[lowest, 1], ring_height, atol=EXACT)
    assert_allclose(vertices[:, 1].min(), ring_height, atol=EXACT)


def test_lid_edge_stops_short_of_the_rim_lip_on_the_same_plane():
    vertices, faces = teapot_mesh(8)
    control = teapot_patch_control_points()
    rim_lip = control[PATCH_PARTS["rim"][0], 0, 0]  # first corner of the rim: its inner lip
    lid_edge = control[PATCH_PARTS["lid"][-1], -1, -1]  # last corner of the lid: its outer edge
    long_loops = [loop for loop in _boundary_loops(faces, len(vertices)) if len(loop) == 4 * 8]
    radius = [np.hypot(vertices[loop, 0], vertices[loop, 2]) for loop in long_loops]
    lid_loop, rim_loop = sorted(range(2), key=lambda k: radius[k].max())
    for loop in long_loops:
        assert_allclose(vertices[loop, 1], rim_lip[1], atol=EXACT)
    assert_allclose(lid_edge[1], rim_lip[1], atol=EXACT)
    assert_allclose(radius[lid_loop].min(), np.hypot(lid_edge[0], lid_edge[2]), atol=EXACT)  # 1.3
    assert_allclose(radius[rim_loop].min(), np.hypot(rim_lip[0], rim_lip[2]), atol=EXACT)  # 1.4
    assert radius[lid_loop].max() < radius[rim_loop].min()  # a gap all round, not a touch


@pytest.mark.parametrize("bottom", [True, False])
@pytest.mark.parametrize("tessellation", [MIN_TESSELLATION, 8, 16])
def test_signed_volume_is_positive(tessellation, bottom):
    # Measured: 25.68 at tessellation 8 with the bottom (about the origin; the mesh is open, so this is the
    # volume it closes with cones to the origin).
    vertices, faces = teapot_mesh(tessellation, bottom=bottom)
    assert _signed_volume(vertices, faces) > 0


def test_every_patch_faces_out_of_the_teapot():
    # At each patch's centre (a mesh vertex: tessellation is even), step 0.01 along the mesh normal: the
    # generalised winding number is ~0 outside and ~1 inside (measured: at most 0.12 and at least 0.96,
    # the worst next to the lid gap). A patch wound inward would swap the two. 0.01 is a tenth of the
    # thinnest feature (the lid gap and the rim's lip).
    vertices, faces = teapot_mesh(8)
    centres = np.stack([bezier_patch_points(k, 0.5, 0.5)[0, 0] for k in teapot_patch_control_points()])
    nearest = cKDTree(vertices).query(centres)[1]
    assert_allclose(vertices[nearest], centres, atol=EXACT)
    vertex_normals = np.zeros_like(vertices)
    np.add.at(vertex_normals, faces.ravel(), np.repeat(_face_cross(vertices, faces), 3, axis=0))
    normals = vertex_normals[nearest] / np.linalg.norm(vertex_normals[nearest], axis=1, keepdims=True)
    outside = _winding_numbers(centres + 0.01 * normals, vertices, faces)
    inside = _winding_numbers(centres - 0.01 * normals, vertices, faces)
    assert np.all(outside < 0.25), np.flatnonzero(outside >= 0.25)
    assert np.all(inside > 0.75), np.flatnonzero(inside <= 0.75)


# --- the mesh: convergence --------------------------------------------------------------------------------


def test_area_at_tessellation_16_and_32_agree_within_half_a_percent():
    # Measured: 52.796 and 52.861, 0.12 % apart.
    area_16, area_32 = _area(*teapot_mesh(16)), _area(*teapot_mesh(32))
    assert abs(area_32 - area_16) / area_32 < 0.005


def test_area_converges_to_the_patch_surface_integral_at_second_order():
    # The triangles' area differs from a smooth surface's by O(h^2): each doubling of the tessellation
    # should divide the error by ~4 (measured 3.96 and 3.99 for 8 -> 16 -> 32; the error at 32 is 0.041 %).
    # The reference is the integral itself, whose 48- and 96-point quadratures agree to 1e-9 (asserted;
    # measured 2e-10), far below the errors whose ratios are taken.
    patches = teapot_patch_control_points()
    exact = _surface_area_by_quadrature(patches, 96)
    assert_allclose(_surface_area_by_quadrature(patches, 48), exact, rtol=1e-9)
    errors = [exact - _area(*teapot_mesh(n)) for n in (8, 16, 32)]
    ratios = [errors[0] / errors[1], errors[1] / errors[2]]
    assert all(3.5 < r < 4.5 for r in ratios), ratios


# --- validation -------------------------------------------------------------------------------------------


@pytest.mark.parametrize("tessellation", [1, 0, -3, 2.5, 8.0, "8", True, None])
def test_bad_tessellation_raises_value_error_naming_it(tessellation):
    with pytest.raises(ValueError, match="^tessellation:"):
        teapot_mesh(tessellation)


def test_numpy_integer_tessellation_is_accepted():
    vertices, faces = teapot_mesh(np.int64(4))
    assert_array_equal(faces, teapot_mesh(4)[1])
    assert_array_equal(vertices, teapot_mesh(4)[0])


#: sha256 (first 16 hex digits) of ``vertices.tobytes() + faces.tobytes()`` (little-endian float64, int64) of
#: ``teapot_mesh(t, bottom=b)`` as the weld by scipy's cKDTree and connected components made them (commit 21818ed),
#: printed by ``python -c "import hashlib; from harness.scene.teapot import teapot_mesh; v, f = teapot_mesh(8);
#: print(hashlib.sha256(v.tobytes() + f.tobytes()).hexdigest()[:16])"``: the NumPy weld that replaced it (no
#: SciPy import, a second of every teapot render) makes the same triangles, bit for bit.
MESH_HASHES_BEFORE_THE_NUMPY_WELD = {
    (2, True): "3a0ab0739576dd27", (2, False): "790dc4af3836ccb1", (3, True): "b93924ae1955cc10",
    (3, False): "87bdaa3f92c4335e", (8, True): "be6fa68feb619d08", (8, False): "cff468dfe3e5986e",
    (17, True): "930664bca99ff294", (17, False): "e24d862954da18c3", (64, True): "d4af0f68cf27eabf",
    (64, False): "e63285d9a77bab35",
}


@pytest.mark.parametrize(("tessellation", "bottom"), sorted(MESH_HASHES_BEFORE_THE_NUMPY_WELD))
def test_mesh_is_bit_identical_to_the_scipy_welds(tessellation, bottom):
    vertices, faces = teapot_mesh(tessellation, bottom=bottom)
    digest = hashlib.sha256(vertices.astype("<f8").tobytes() + faces.astype("<i8").tobytes()).hexdigest()[:16]
    assert digest == MESH_HASHES_BEFORE_THE_NUMPY_WELD[tessellation, bottom]


def _scipy_clusters(points: np.ndarray, tolerance: float) -> np.ndarray:
    pairs = cKDTree(points).query_pairs(tolerance, output_type="ndarray")
    adjacency = coo_array((np.ones(len(pairs)), (pairs[:, 0], pairs[:, 1])), shape=(len(points),) * 2)
    return connected_components(adjacency, directed=False)[1]


@pytest.mark.parametrize("seed", range(5))
def test_weld_merges_the_clusters_scipy_finds_in_order_of_first_appearance(seed):
    # Points in clusters straddling cell sides, chains of near pairs (merged transitively) and loners: a
    # partition equal to scipy's, each cluster numbered by its first point.
    rng = np.random.default_rng(seed)
    tolerance = 1e-3
    centres = rng.uniform(-0.05, 0.05, (200, 3))
    points = np.concatenate([centres, centres + rng.normal(0, 0.3 * tolerance, centres.shape),
                             centres + [0.9 * tolerance, 0, 0], centres + [1.8 * tolerance, 0, 0]])
    points = points[rng.permutation(len(points))]
    welded, index = _weld(points, tolerance)
    clusters = _scipy_clusters(points, tolerance)
    _, first, expected_index = np.unique(clusters, return_index=True, return_inverse=True)
    rank = np.empty_like(first)
    rank[np.argsort(first)] = np.arange(len(first))
    assert_array_equal(index, rank[expected_index])
    assert_array_equal(welded, points[np.sort(first)])
