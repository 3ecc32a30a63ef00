"""OBJ polygons as triangles: a non-convex face covers its own area (no more), a convex one is the fan it always
was, a face that crosses itself is refused at its line; and the vectorised OBJ reading is the statement-by-
statement one, faster."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from harness.errors import SceneError
from harness.scene import wavefront
from harness.scene.polygons import newell_normals, triangulate
from harness.scene.wavefront import read_obj

#: Areas are sums of float64 cross products of coordinates of order 1: a relative error of a few ulps per
#: triangle, far below this.
AREA_RTOL = 1e-9

#: An L (a 2 x 2 square less its upper right quarter: area 3), listed from a corner next to the reflex one,
#: from which a fan would cut a triangle outside the L.
L_SHAPE = [(2, 1), (1, 1), (1, 2), (0, 2), (0, 0), (2, 0)]


def _triangle_areas(points: np.ndarray, triangles: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Signed areas of ``triangles`` of ``points``, positive where they turn as ``normal`` says."""
    a, b, c = (points[triangles[:, k]] for k in range(3))
    return np.cross(b - a, c - a) @ (normal / np.linalg.norm(normal)) / 2


def _obj(tmp_path, corners, faces: str):
    path = tmp_path / "model.obj"
    path.write_text("".join(f"v {x} {y} {z}\n" for x, y, z in corners) + faces)
    return path


def test_an_l_shaped_face_covers_exactly_its_area(tmp_path):
    mesh = read_obj(_obj(tmp_path, [(x, y, 0) for x, y in L_SHAPE], "f 1 2 3 4 5 6\n"))
    areas = _triangle_areas(mesh.positions, mesh.faces, np.array([0.0, 0.0, 1.0]))
    assert len(mesh.faces) == 4
    assert (areas > 0).all() and math.isclose(np.abs(areas).sum(), 3.0, rel_tol=AREA_RTOL)


def test_a_convex_face_is_the_fan_from_its_first_corner(tmp_path):
    hexagon = [(math.cos(t), math.sin(t), 0.1 * math.sin(3 * t)) for t in np.linspace(0, 2 * np.pi, 7)[:-1]]
    mesh = read_obj(_obj(tmp_path, hexagon, "f 1 2 3 4 5 6\n"))
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3], [0, 3, 4], [0, 4, 5]]


@pytest.mark.parametrize(("corners", "face", "edges"), [
    ([(0, 0, 0), (1, 1, 0), (1, 0, 0), (0, 1, 0)], "f 1 2 3 4", "corner 1 to 2 crosses the edge from corner 3 to 4"),
    ([(math.cos(t), math.sin(t), 0) for t in np.linspace(0, 2 * np.pi, 6)[:-1]], "f 1 3 5 2 4",
     "corner 1 to 2 crosses the edge from corner 3 to 4"),
], ids=["bowtie", "pentagram"])
def test_a_face_that_crosses_itself_is_refused_at_its_line(tmp_path, corners, face, edges):
    path = _obj(tmp_path, corners, f"# a comment\n{face}\n")
    with pytest.raises(SceneError, match=rf"model\.obj:{len(corners) + 2}: f: the polygon crosses itself .*{edges}"):
        read_obj(path)


def test_a_face_of_zero_area_is_kept_as_its_fan(tmp_path):
    """As a zero-area triangle is: it draws nothing, and a mesh may have a few."""
    mesh = read_obj(_obj(tmp_path, [(0, 0, 0), (1, 0, 0), (2, 0, 0), (3, 0, 0)], "f 1 2 3 4\n"))
    assert mesh.faces.tolist() == [[0, 1, 2], [0, 2, 3]]


def _rotation(angles) -> np.ndarray:
    a, b, c = angles
    rx = np.array([[1, 0, 0], [0, math.cos(a), -math.sin(a)], [0, math.sin(a), math.cos(a)]])
    ry = np.array([[math.cos(b), 0, math.sin(b)], [0, 1, 0], [-math.sin(b), 0, math.cos(b)]])
    rz = np.array([[math.cos(c), -math.sin(c), 0], [math.sin(c), math.cos(c), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _polygon(angles: list[float], radii: list[float], rotation, clockwise: bool) -> np.ndarray:
    """A simple polygon, star-shaped around the origin (corners in order of angle), turned into 3-D."""
    order = np.argsort(angles)
    t, r = np.asarray(angles)[order], np.asarray(radii)[order]
    xy = np.stack([r * np.cos(t), r * np.sin(t), np.zeros_like(t)], axis=1)
    return (xy[::-1] if clockwise else xy) @ _rotation(rotation).T


def _shoelace(points_2d: np.ndarray) -> float:
    x, y = points_2d[:, 0], points_2d[:, 1]
    return abs(float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))) / 2


@st.composite
def simple_polygons(draw):
    """Star polygons (radii alternating between two values) and random star-shaped ones, in any plane, of
    either orientation: (corners (n, 3), area)."""
    n = draw(st.integers(4, 24))
    # Angles at least a little apart, so that no three corners are collinear by accident of rounding.
    gaps = draw(st.lists(st.floats(0.2, 1.0), min_size=n, max_size=n))
    angles = (np.cumsum(gaps) / sum(gaps) * 2 * np.pi).tolist()
    if draw(st.booleans()):
        inner, outer = draw(st.floats(0.1, 0.6)), draw(st.floats(0.7, 1.0))
        radii = [outer if k % 2 else inner for k in range(n)]
    else:
        radii = draw(st.lists(st.floats(0.1, 1.0), min_size=n, max_size=n))
    rotation = draw(st.tuples(*[st.floats(-math.pi, math.pi)] * 3))
    corners = _polygon(angles, radii, rotation, draw(st.booleans()))
    order = np.argsort(angles)
    t, r = np.asarray(angles)[order], np.asarray(radii)[order]
    return corners, _shoelace(np.stack([r * np.cos(t), r * np.sin(t)], axis=1))


@given(simple_polygons())
def test_a_simple_polygon_becomes_n_minus_2_triangles_that_cover_its_area_turning_as_it_does(polygon):
    corners, area = polygon
    n = len(corners)
    triangles, source = triangulate(corners, np.arange(n), np.array([n]))
    areas = _triangle_areas(corners, triangles, newell_normals(corners[None])[0])
    assert len(triangles) == n - 2 and (source == 0).all()
    assert (areas > 0).all(), "a triangle turns against the face"
    assert math.isclose(areas.sum(), area, rel_tol=AREA_RTOL)


@given(st.integers(3, 40), st.floats(0.0, 2 * math.pi))
def test_a_convex_polygon_becomes_the_fan_it_always_was(n, phase):
    t = phase + np.linspace(0, 2 * np.pi, n + 1)[:-1]
    corners = np.stack([np.cos(t), np.sin(t), np.zeros(n)], axis=1)
    triangles, _ = triangulate(corners, np.arange(n), np.array([n]))
    assert triangles.tolist() == [[0, k, k + 1] for k in range(1, n - 1)]


#: An OBJ with everything the vectorised reading must get as the statement-by-statement one does: comments,
#: vertex colours, negative indices, polygons, a usemtl used twice, statements it warns about.
VARIED = """# exported
mtllib m.mtl
v 0 0 0
v 2 0 0 1 0.5 0.25
v 2 1 0
v 1 1 0
v 1 2 0   # a comment after a vertex
v 0 2 0
vn 0 0 1
vn 0 0 -1
usemtl a
f 1//1 2//1 3//1 4//1 5//1 6//1
o part
usemtl b
s 1
f -6//-2 -5//-2 -4//-2
usemtl a
f 1//2 3//2 4//1
"""


def test_the_vectorised_reading_is_the_statement_by_statement_one(tmp_path):
    path = tmp_path / "varied.obj"
    path.write_text(VARIED)
    text = wavefront._text(path, "OBJ")
    plain = wavefront._read_plain(path, text, wavefront._Unsupported(path), lambda message: None)
    statements = wavefront._read_statements(path, list(wavefront._lines(text)), wavefront._Unsupported(path))
    for name in ("positions", "normals", "pairs", "corners", "sizes", "lines", "polygon_group"):
        assert np.array_equal(getattr(plain, name), getattr(statements, name)), name
    assert (plain.groups, plain.group_lines, plain.mtllibs) == (statements.groups, statements.group_lines,
                                                                statements.mtllibs)


@pytest.mark.parametrize("corner", ["1/1/", "1 /1", "+1", "1e0", "99999999999999999999"])
def test_a_corner_the_vectorised_reading_does_not_know_goes_to_the_statement_by_statement_one(tmp_path, corner):
    path = tmp_path / "odd.obj"
    path.write_text(f"v 0 0 0\nv 1 0 0\nv 0 1 0\nvt 0 0\nf {corner} 2 3\n")
    text = wavefront._text(path, "OBJ")
    with pytest.raises(wavefront._Irregular):
        wavefront._read_plain(path, text, wavefront._Unsupported(path), lambda message: None)


def test_a_large_obj_reports_its_progress_a_small_one_does_not(tmp_path, monkeypatch):
    path = _obj(tmp_path, [(x, y, 0) for x, y in L_SHAPE], "f 1 2 3 4 5 6\n")
    messages = []
    read_obj(path, messages.append)
    assert messages == []
    monkeypatch.setattr(wavefront, "PROGRESS_BYTES", 1)
    path.write_text(path.read_text() + "# changed, so not the cached reading\n")
    read_obj(path, messages.append)
    assert messages and all(m.startswith("model.obj: ") for m in messages)


def test_a_large_obj_read_where_a_render_loads_its_mesh_reports_on_stderr_but_not_with_json(tmp_path, monkeypatch,
                                                                                            capsys):
    """``render`` passes no callback down to the read: the command line's :func:`harness.progress.reporting`
    gets its messages."""
    from harness.cli import main

    monkeypatch.setattr(wavefront, "PROGRESS_BYTES", 1)
    model = _obj(tmp_path, [(x, y, 0) for x, y in L_SHAPE], "f 1 2 3 4 5 6\n")
    assert main(["import", str(model), "--out", str(tmp_path / "model.toml"), "--json"]) == 0
    capsys.readouterr()
    for json_output, changed in ((True, "a"), (False, "b")):
        model.write_text(model.read_text() + f"# {changed}: not the cached reading\n")
        assert main(["render", str(tmp_path / "model.toml"), "--backend", "raster", "--size", "8x6", "--out",
                     str(tmp_path / f"{changed}.exr"), *(["--json"] if json_output else [])]) == 0
        reading = [line for line in capsys.readouterr().err.splitlines() if line.startswith("model.obj: ")]
        assert (reading == []) if json_output else reading


def test_an_obj_edited_after_it_was_triangulated_is_read_again(tmp_path):
    from harness.scene import load_scene
    from harness.scene.geometry import triangulate

    model = _obj(tmp_path, [(0, 0, 0), (1, 0, 0), (0, 1, 0)], "f 1 2 3\n")
    from harness.cli import main

    assert main(["import", str(model), "--out", str(tmp_path / "model.toml"), "--json"]) == 0
    (obj,) = load_scene(tmp_path / "model.toml").objects
    assert len(triangulate(obj).faces) == 1
    model.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 2 4 3\n")
    assert len(triangulate(obj).faces) == 2
