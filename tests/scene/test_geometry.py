"""Triangulations: on the true surface, outward, and with the seed's averaged vertex normals."""

from __future__ import annotations

import math

import numpy as np
import pytest

from harness.errors import SceneError
from harness.scene import load_scene, loads
from harness.scene.geometry import average_unit_normals, unit_face_normals

HEADER = """
[camera]
origin = [0, 0, 5]
target = [0, 0, 0]
fov = 40
width = 32
height = 24
[materials.m]
kd = 0.5
"""


def _only_object(text: str):
    return loads(HEADER + text).objects[0]


def _outward_fraction(tri, inside: np.ndarray) -> float:
    centroids = tri.p_world[tri.faces].mean(axis=1)
    return float(np.mean(np.einsum("ij,ij->i", tri.face_normals, centroids - inside) > 0))


def test_sphere_vertices_lie_on_the_sphere_and_faces_point_outward():
    sphere = _only_object('[[objects]]\nshape = "sphere"\nmaterial = "m"\ncenter = [1, 2, 3]\nradius = 2\n'
                          "tessellation = 16")
    tri = sphere.triangulate()
    np.testing.assert_allclose(np.linalg.norm(tri.p_world - [1, 2, 3], axis=1), 2.0, rtol=1e-12)
    assert _outward_fraction(tri, np.array([1.0, 2, 3])) == 1.0
    assert (np.linalg.norm(tri.face_normals, axis=1) > 0).all()  # pole triangles that collapse are dropped


def test_sphere_vertex_normals_are_continuous_across_the_uv_seam():
    tri = _only_object('[[objects]]\nshape = "sphere"\nmaterial = "m"\nradius = 1\ntessellation = 12').triangulate()
    keys = np.round(tri.p_world, 9)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    for k in np.unique(inverse):
        same = tri.n_world[inverse.ravel() == k]
        np.testing.assert_allclose(same - same[0], 0.0, atol=1e-12)


def test_vertex_normal_is_the_normalised_mean_of_adjacent_unit_face_normals():
    # A vertex at the apex of four faces of different areas: the seed averages unit normals, not areas.
    p = np.array([[0, 0, 1.0], [1, 0, 0], [0, 3, 0], [-1, 0, 0], [0, -1, 0]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 1]])
    expected = unit_face_normals(p, faces).sum(axis=0)
    expected /= np.linalg.norm(expected)
    np.testing.assert_allclose(average_unit_normals(p, faces)[0], expected, atol=1e-15)


def test_rectangle_spans_its_size_with_the_requested_normal():
    rect = _only_object('[[objects]]\nshape = "rectangle"\nmaterial = "m"\ncenter = [0, -1, 0]\nnormal = [0, 1, 0]\n'
                        "size = [4, 2]\ntessellation = 3")
    tri = rect.triangulate()
    assert len(tri.faces) == 2 * 3 * 3
    np.testing.assert_allclose(tri.face_normals, np.tile([0, 1, 0], (18, 1)), atol=1e-15)
    area = 0.5 * np.linalg.norm(np.cross(tri.p_world[tri.faces[:, 1]] - tri.p_world[tri.faces[:, 0]],
                                         tri.p_world[tri.faces[:, 2]] - tri.p_world[tri.faces[:, 0]]), axis=1)
    assert math.isclose(area.sum(), 8.0)
    extent = np.ptp(tri.p_world, axis=0)
    np.testing.assert_allclose(sorted(extent), [0, 2, 4], atol=1e-12)


def test_cylinder_normals_are_radial_and_outward():
    cyl = _only_object('[[objects]]\nshape = "cylinder"\nmaterial = "m"\np0 = [0, -1, 0]\np1 = [0, 1, 0]\n'
                       "radius = 0.5\ntessellation = 10")
    tri = cyl.triangulate()
    radial = tri.p_world * [1, 0, 1]
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    np.testing.assert_allclose(tri.n_world, radial, atol=1e-12)
    assert _outward_fraction(tri, tri.p_world[tri.faces].mean(axis=1) * [0, 1, 0]) == 1.0  # axis points


def test_smooth_false_gives_each_triangle_its_face_normal():
    tri = _only_object('[[objects]]\nshape = "sphere"\nmaterial = "m"\nradius = 1\ntessellation = 8\n'
                       "smooth = false").triangulate()
    assert len(tri.p_world) == 3 * len(tri.faces)
    np.testing.assert_allclose(tri.n_world.reshape(-1, 3, 3), np.repeat(tri.face_normals[:, None], 3, 1))


def test_mesh_file_vertex_normals_are_used_when_present(write_scene, tmp_path):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0.6 0.8\nvn 0 0.6 0.8\nvn 0 0.6 0.8\n"
                                      "f 1//1 2//2 3//3\n")
    path = write_scene(HEADER + '[[objects]]\nshape = "mesh"\nmaterial = "m"\nfile = "tri.obj"')
    tri = load_scene(path).objects[0].triangulate()
    np.testing.assert_allclose(tri.n_world, np.tile([0, 0.6, 0.8], (3, 1)), atol=1e-7)


def test_mesh_file_without_normals_gets_averaged_face_normals(write_scene, tmp_path):
    (tmp_path / "tri.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    path = write_scene(HEADER + '[[objects]]\nshape = "mesh"\nmaterial = "m"\nfile = "tri.obj"\n'
                       "translate = [0, 0, 1]\nscale = 2")
    tri = load_scene(path).objects[0].triangulate()
    np.testing.assert_allclose(tri.n_world, np.tile([0, 0, 1.0], (3, 1)))
    np.testing.assert_allclose(tri.p_world[1], [2, 0, 1])


@pytest.mark.parametrize(
    ("obj", "fragment"),
    [
        ("v 0 0 0\nv 1 0 0\nv 2 0 0\nf 1 2 3\n", "every triangle is degenerate"),
        ("v 0 0 0\nv 1 0 nan\nv 0 1 0\nf 1 2 3\n", r"bad.obj:2: v: must be finite, got nan"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nvn 0 0 0\nvn 0 0 1\nvn 0 0 1\nf 1//1 2//2 3//3\n", "vertex normal 0 is zero"),
    ],
)
def test_broken_mesh_files_are_clear_errors(write_scene, tmp_path, obj, fragment):
    (tmp_path / "bad.obj").write_text(obj)
    path = write_scene(HEADER + '[[objects]]\nshape = "mesh"\nmaterial = "m"\nfile = "bad.obj"')
    with pytest.raises(SceneError, match=fragment) as info:
        load_scene(path).objects[0].triangulate()
    assert "bad.obj" in str(info.value) and "objects[0].file" in str(info.value)


def test_mirroring_scale_keeps_faces_outward(write_scene, tmp_path):
    # An outward-wound tetrahedron, mirrored in z: faces must still point away from its centre.
    (tmp_path / "tet.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n")
    path = write_scene(HEADER + '[[objects]]\nshape = "mesh"\nmaterial = "m"\nfile = "tet.obj"\nscale = [1, 1, -1]')
    tri = load_scene(path).objects[0].triangulate()
    assert tri.p_world[:, 2].min() == -1.0
    assert _outward_fraction(tri, tri.p_world.mean(axis=0)) == 1.0


def test_bounding_sphere_encloses_every_object_and_the_camera(scenes_dir):
    scene = load_scene(scenes_dir / "directional_scene.toml")
    center, radius = scene.bounding_sphere()
    for obj in scene.objects:
        assert (np.linalg.norm(obj.triangulate().p_world - center, axis=1) <= radius).all()
    assert np.linalg.norm(np.asarray(scene.camera.origin) - center) <= radius


def test_vertex_normal_does_not_depend_on_how_polygons_are_split_into_triangles():
    # A vertex shared by one quad (split in two coplanar triangles) and one triangle: each polygon counts once.
    p = np.array([[0, 0, 0.0], [1, 0, 0], [1, 1, 0], [0, 1, 0], [-1, 0, 1.0]])
    faces = np.array([[0, 1, 2], [0, 2, 3], [0, 3, 4]])
    fn = unit_face_normals(p, faces)
    expected = fn[0] + fn[2]
    np.testing.assert_allclose(average_unit_normals(p, faces)[0], expected / np.linalg.norm(expected), atol=1e-15)
