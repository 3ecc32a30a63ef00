"""OBJ/MTL in: the file's materials per usemtl group, its normals, and every problem located at file and line."""

from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from wavefront_models import SCENE, write_sphere_obj, write_sphere_scene

from harness.errors import HarnessWarning, SceneError
from harness.scene import load_scene
from harness.scene.geometry import average_unit_normals
from harness.scene.wavefront import read_mtl, read_obj


def _quiet_load(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", HarnessWarning)
        return load_scene(path)


def _scene_with(tmp_path, obj_text: str, mtl_text: str | None = None, extra: str = "", materials: str = ""):
    (tmp_path / "m.obj").write_text(obj_text)
    if mtl_text is not None:
        (tmp_path / "m.mtl").write_text(mtl_text)
    path = tmp_path / "scene.toml"
    path.write_text(SCENE + materials + f'\n[[objects]]\nshape = "mesh"\nfile = "m.obj"\n{extra}')
    return path


QUADS = "mtllib m.mtl\nv 0 0 0\nv 1 0 0\nv 1 1 0\nv 0 1 0\nv 2 0 0\nv 2 1 0\nusemtl a\nf 1 2 3 4\nusemtl b\nf 2 5 6 3\n"
MTL_AB = "newmtl a\nKd 0.5 0.25 0.125\nKa 0.1\nKs 0.2\nNs 30\nnewmtl b\nKd 0.3\n"


def test_each_usemtl_group_becomes_an_object_with_the_mtl_coefficients(tmp_path):
    scene = _quiet_load(_scene_with(tmp_path, QUADS, MTL_AB))
    assert [o.name for o in scene.objects] == ["mesh0/a", "mesh0/b"]
    assert [o.index for o in scene.objects] == [0, 1] and {o.key for o in scene.objects} == {"objects[0]"}
    a, b = (scene.material_of(o) for o in scene.objects)
    assert (a.kd, a.ka, a.ks, a.n) == ((0.5, 0.25, 0.125), (0.1,) * 3, (0.2,) * 3, 30.0)
    # What MTL leaves out takes the scene format's defaults.
    assert (b.kd, b.ka, b.ks, b.n) == ((0.3,) * 3, (0.0,) * 3, (0.0,) * 3, 10.0)
    # Quads are split into two triangles each, and each object holds only its own.
    first, second = (o.triangulate() for o in scene.objects)
    assert len(first.faces) == len(second.faces) == 2
    assert first.p_world[:, 0].max() == 1.0 and second.p_world[:, 0].min() == 1.0


def test_usemtl_switching_mid_file_collects_each_materials_faces(tmp_path):
    path = write_sphere_scene(tmp_path, normals=False)
    scene = _quiet_load(path)
    assert [o.name for o in scene.objects] == ["mesh0/red", "mesh0/blue"]
    red, blue = (o.triangulate() for o in scene.objects)
    assert (red.p_world[red.faces].mean(axis=1)[:, 1] > 0).all()
    assert (blue.p_world[blue.faces].mean(axis=1)[:, 1] < 0).all()
    obj = read_obj(tmp_path / "sphere.obj")
    assert len(red.faces) + len(blue.faces) == len(obj.faces)
    switches = (tmp_path / "sphere.obj").read_text().count("usemtl")
    assert switches > 2  # the groups really are interleaved in the file


def test_without_vn_the_normals_are_the_seeds_average_over_the_whole_mesh_across_materials(tmp_path):
    scene = _quiet_load(write_sphere_scene(tmp_path, normals=False))
    obj = read_obj(tmp_path / "sphere.obj")
    expected = average_unit_normals(obj.positions, obj.faces)
    for o in scene.objects:
        tri = o.triangulate()
        # Each vertex's normal is the one of the whole sphere, also on the equator where the materials meet.
        index = [int(np.flatnonzero((obj.positions == p).all(axis=1))[0]) for p in tri.p_world]
        np.testing.assert_allclose(tri.n_world, expected[index], atol=1e-12)


def test_the_files_vn_are_used_where_present(tmp_path):
    scene = _quiet_load(write_sphere_scene(tmp_path, normals=True))
    for o in scene.objects:
        tri = o.triangulate()
        np.testing.assert_allclose(tri.n_world, tri.p_world / np.linalg.norm(tri.p_world, axis=1)[:, None],
                                   atol=1e-12)


def test_corners_without_vn_get_the_average_and_the_others_keep_theirs(tmp_path):
    obj = "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0.5\nvn 0 0.6 0.8\nf 1//1 2//1 3//1\nf 2 4 3\n"
    tri = _quiet_load(_scene_with(tmp_path, obj, extra='material = "m"', materials="[materials.m]\n")
                      ).objects[0].triangulate()
    given = np.isclose(tri.n_world, [0, 0.6, 0.8]).all(axis=1)
    assert given.sum() == 3  # the first face's corners
    np.testing.assert_allclose(np.linalg.norm(tri.n_world, axis=1), 1.0)


def test_smooth_false_gives_face_normals_whatever_the_file_says(tmp_path):
    scene = _quiet_load(write_sphere_scene(tmp_path, normals=True, extra="smooth = false"))
    for o in scene.objects:
        tri = o.triangulate()
        np.testing.assert_allclose(tri.n_world.reshape(-1, 3, 3), np.repeat(tri.face_normals[:, None], 3, 1))


def test_a_material_key_gives_the_whole_mesh_one_scene_material_without_reading_the_mtl(tmp_path):
    scene = load_scene(_scene_with(tmp_path, QUADS, None, extra='material = "m"', materials="[materials.m]\n"))
    assert [o.name for o in scene.objects] == ["mesh0"] and len(scene.objects[0].triangulate().faces) == 4


def test_a_materials_table_maps_usemtl_names_to_scene_materials(tmp_path):
    scene = _quiet_load(_scene_with(tmp_path, QUADS, MTL_AB, extra='[objects.materials]\na = "gold"\n',
                                    materials="[materials.gold]\nkd = 0.9\n"))
    assert [o.material for o in scene.objects] == ["gold", "m.mtl:b"]


def test_negative_indices_count_back_from_the_last_vertex(tmp_path):
    obj = "mtllib m.mtl\nusemtl a\nv 0 0 0\nv 1 0 0\nv 0 1 0\nf -3 -2 -1\n"
    tri = _quiet_load(_scene_with(tmp_path, obj, MTL_AB)).objects[0].triangulate()
    np.testing.assert_allclose(tri.p_world, [[0, 0, 0], [1, 0, 0], [0, 1, 0]])


def test_unsupported_statements_are_warned_once_each_with_file_and_line(tmp_path):
    mtl = MTL_AB + "map_Kd a.png\nd 0.5\nmap_Kd b.png\nNi 1.5\nillum 4\nmap_Kd c.png\n"
    obj = QUADS + "s 1\nl 1 2\n"
    with pytest.warns(HarnessWarning) as caught:
        load_scene(_scene_with(tmp_path, obj, mtl))
    messages = sorted(str(w.message) for w in caught)
    mtl_path, obj_path = tmp_path / "m.mtl", tmp_path / "m.obj"
    assert messages == sorted([
        f"{mtl_path}:8: map_Kd: a texture map is not supported; ignored (and 2 more lines)",
        f"{mtl_path}:9: d: transparency (dissolve) is not supported; ignored",
        f"{mtl_path}:11: Ni: an index of refraction is not supported; ignored",
        f"{mtl_path}:12: illum 4: ray-traced reflection, refraction or shadows is not supported; read as illum 2",
        f"{obj_path}:12: s: smoothing groups (normals come from the file's vn, else the seed's average; smooth = "
        "false gives face normals) is not supported; ignored",
        f"{obj_path}:13: l: line elements is not supported; ignored",
    ])


def test_illum_1_is_ambient_and_diffuse_only(tmp_path):
    (tmp_path / "x.mtl").write_text("newmtl a\nKd 0.5\nKs 0.7\nNs 20\nillum 1\nnewmtl b\nKs 0.7\nillum 2\n")
    materials = read_mtl(tmp_path / "x.mtl")
    assert "ks" not in materials["a"].coefficients and materials["b"].coefficients["ks"] == (0.7,) * 3


@pytest.mark.parametrize(
    ("obj", "mtl", "where", "fragment"),
    [
        (QUADS, None, "m.obj:1: mtllib", "m.mtl not found"),
        (QUADS.replace("usemtl b", "usemtl c"), MTL_AB, "m.obj:10: usemtl", "material 'c' is not defined in m.mtl "
                                                                          "(defined: a, b)"),
        (QUADS, MTL_AB.replace("Ns 30", "Ns -3"), "m.mtl:5: Ns", "must be >= 0, got -3"),
        (QUADS, MTL_AB.replace("Ka 0.1", "Ka 0.1 -0.2 0"), "m.mtl:3: Ka", "must be >= 0"),
        (QUADS, MTL_AB.replace("Kd 0.3", "Kd nan"), "m.mtl:7: Kd", "must be finite, got nan"),
        (QUADS, MTL_AB.replace("Kd 0.3", "Kd inf 0 0"), "m.mtl:7: Kd", "must be finite, got inf"),
        (QUADS, MTL_AB.replace("Kd 0.3", "Kd grey"), "m.mtl:7: Kd", "expected a number, got 'grey'"),
        (QUADS, "Kd 0.3\n" + MTL_AB, "m.mtl:1: Kd", "comes before any newmtl"),
        (QUADS, MTL_AB + "newmtl a\n", "m.mtl:8: newmtl", "material 'a' is defined twice (first on line 1)"),
        (QUADS.replace("f 2 5 6 3", "f 2 5 9"), MTL_AB, "m.obj:11: f", "vertex index 9 is out of range (6 defined"),
        (QUADS.replace("f 2 5 6 3", "f 2 5"), MTL_AB, "m.obj:11: f", "a face needs at least 3 vertices"),
        (QUADS.replace("v 2 1 0", "v 2 1"), MTL_AB, "m.obj:7: v", "expected 3 to 6 numbers, got 2"),
        ("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n", MTL_AB, "m.obj:4: f", "a face before any usemtl has no material"),
    ],
)
def test_problems_in_the_files_name_file_and_line(tmp_path, obj, mtl, where, fragment):
    with pytest.raises(SceneError) as info, warnings.catch_warnings():
        warnings.simplefilter("ignore", HarnessWarning)
        load_scene(_scene_with(tmp_path, obj, mtl)).objects[0].triangulate()
    assert str(info.value).startswith(f"{tmp_path / where}: ") and fragment in str(info.value), str(info.value)


@pytest.mark.parametrize(
    ("extra", "materials", "key", "fragment"),
    [
        ('[objects.materials]\nc = "gold"\n', "[materials.gold]\n", "objects[0].materials.c",
         "m.obj has no usemtl 'c' (it uses 'a', 'b')"),
        ('[objects.materials]\na = "silver"\n', "[materials.gold]\n", "objects[0].materials.a",
         "unknown material 'silver'"),
        ('material = "gold"\n[objects.materials]\na = "gold"\n', "[materials.gold]\n", "objects[0].materials",
         "not both"),
    ],
)
def test_bad_material_mappings_name_the_key(tmp_path, extra, materials, key, fragment):
    with pytest.raises(SceneError, match=re.escape(f"{key}: ") + ".*" + re.escape(fragment)):
        _quiet_load(_scene_with(tmp_path, QUADS, MTL_AB, extra=extra, materials=materials))


def test_a_non_obj_mesh_without_a_material_is_refused_with_the_reason(tmp_path):
    import trimesh

    trimesh.creation.box().export(tmp_path / "box.glb")
    path = tmp_path / "scene.toml"
    path.write_text(SCENE + '\n[[objects]]\nshape = "mesh"\nfile = "box.glb"\n')
    with pytest.raises(SceneError, match=r"objects\[0\]\.material: missing required key: a \.glb file brings no "
                                         r"Phong materials .*metallic-roughness"):
        load_scene(path)


def test_gltf_geometry_and_normals_come_with_their_node_transforms(tmp_path):
    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=2)
    normals = np.asarray(sphere.vertex_normals).copy()
    placed = trimesh.Scene()
    placed.add_geometry(sphere, transform=trimesh.transformations.translation_matrix([3.0, 0.0, 0.0]))
    placed.export(tmp_path / "ball.glb")
    path = tmp_path / "scene.toml"
    path.write_text(SCENE + '[materials.m]\n\n[[objects]]\nshape = "mesh"\nfile = "ball.glb"\nmaterial = "m"\n')
    tri = load_scene(path).objects[0].triangulate()
    np.testing.assert_allclose(tri.p_world.mean(axis=0), [3.0, 0.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(tri.p_world - [3, 0, 0], axis=1), 1.0, atol=1e-6)
    # The file's normals (the sphere's radial directions), not recomputed ones.
    np.testing.assert_allclose(np.sort(tri.n_world, axis=0), np.sort(normals, axis=0), atol=1e-6)


def test_the_sphere_model_writes_what_it_says(tmp_path):
    obj = read_obj(write_sphere_obj(tmp_path, normals=True))
    assert obj.groups == ("red", "blue") and obj.has_normals


def test_an_mtllib_name_with_spaces_is_the_file_beside_the_obj(tmp_path):
    from harness.scene.wavefront import obj_materials

    (tmp_path / "my matérial.mtl").write_text(MTL_AB, encoding="utf-8")
    (tmp_path / "m.obj").write_text("mtllib my matérial.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl a\nf 1 2 3\n",
                                    encoding="utf-8")
    obj = read_obj(tmp_path / "m.obj")
    assert [p.name for p, _ in obj.mtllibs] == ["my matérial.mtl"]
    assert obj_materials(obj, obj.groups)["a"].coefficients["kd"] == (0.5, 0.25, 0.125)


def test_several_mtllib_files_on_one_line_are_each_read(tmp_path):
    (tmp_path / "a.mtl").write_text("newmtl a\nKd 0.5\n")
    (tmp_path / "b.mtl").write_text("newmtl b\nKd 0.3\n")
    (tmp_path / "m.obj").write_text("mtllib a.mtl b.mtl\nv 0 0 0\nv 1 0 0\nv 0 1 0\nusemtl b\nf 1 2 3\n")
    assert [p.name for p, _ in read_obj(tmp_path / "m.obj").mtllibs] == ["a.mtl", "b.mtl"]
