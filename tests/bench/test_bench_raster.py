"""``harness bench raster`` with its OpenGL column (``gl_ms``, ``gl_ratio``, ``gl_renderer``, ``gl_unavailable``),
``--no-gl`` and ``--size`` as a side or WIDTHxHEIGHT. Structure only: no timing is asserted (timings are noisy).
"""

from __future__ import annotations

import json
import sys

import pytest
from environment_support import require_egl

from harness.bench import opengl, raster
from harness.bench.raster import bench_case, bench_scene
from harness.cli import main
from harness.raster import render

BENCH = ["bench", "raster", "--triangles", "1000", "--repeats", "1", "--no-mitsuba"]


@pytest.fixture(scope="module")
def egl():
    require_egl()


def bench_json(capsys, *extra) -> list[dict]:
    assert main([*BENCH, *extra, "--json"]) == 0
    return json.loads(capsys.readouterr().out)


def test_bench_case_without_moderngl_has_a_reason_and_no_figures(monkeypatch):
    monkeypatch.setitem(sys.modules, "moderngl", None)  # import moderngl raises ImportError
    record = bench_case(100, 16, "flat", repeats=1)
    assert record["gl_ms"] is None and record["gl_ratio"] is None and record["gl_renderer"] is None
    assert record["gl_unavailable"] == f"not installed ({opengl.INSTALL_HINT})"
    assert record["ms_per_frame"] > 0 and (record["width"], record["height"]) == (16, 16)


def test_bench_case_takes_width_and_height(egl):
    record = bench_case(200, (24, 16), "phong", repeats=1)
    assert (record["width"], record["height"]) == (24, 16)
    assert record["gl_ms"] > 0 and record["gl_unavailable"] is None


def test_bench_raster_has_the_gl_columns(egl, capsys):
    records = bench_json(capsys, "--size", "64")
    assert [r["shading"] for r in records] == ["flat", "gouraud", "phong"]
    for r in records:
        assert r["gl_ms"] > 0 and r["gl_ratio"] == pytest.approx(r["ms_per_frame"] / r["gl_ms"])
        assert r["gl_renderer"] and r["gl_unavailable"] is None
        assert (r["width"], r["height"]) == (64, 64)
        # Each side's frame is stated: the colour image only, one draw call for the bench's one sphere.
        assert (r["frame"], r["gl_frame"], r["gl_draw_calls"]) == (raster.FRAME, opengl.FRAME, 1)
    assert main([*BENCH, "--size", "64", "--shading", "phong"]) == 0
    out = capsys.readouterr().out
    assert "OpenGL ms" in out and "ours / OpenGL" in out
    assert f"OpenGL baseline: {records[0]['gl_renderer']}" in out
    assert f"our frame: {raster.FRAME}" in out
    assert f"OpenGL's frame: {opengl.FRAME}; draw calls per frame here: 1" in out


def test_bench_raster_no_gl(capsys):
    records = bench_json(capsys, "--size", "32", "--no-gl", "--shading", "gouraud")
    assert len(records) == 1
    assert records[0]["gl_ms"] is None and records[0]["gl_ratio"] is None
    assert records[0]["gl_unavailable"] == "skipped"
    assert records[0]["gl_frame"] is None and records[0]["gl_draw_calls"] is None
    assert main([*BENCH, "--size", "32", "--no-gl", "--shading", "gouraud"]) == 0
    assert "OpenGL baseline" not in capsys.readouterr().out


def test_bench_raster_says_once_that_gl_is_not_installed(monkeypatch, capsys):
    monkeypatch.setitem(sys.modules, "moderngl", None)
    assert main([*BENCH, "--size", "16"]) == 0
    lines = [line for line in capsys.readouterr().out.splitlines() if "OpenGL baseline" in line]
    assert lines == [f"OpenGL baseline: not installed ({opengl.INSTALL_HINT})"]
    records = bench_json(capsys, "--size", "16", "--shading", "flat")
    assert records[0]["gl_ms"] is None and records[0]["gl_unavailable"].startswith("not installed")


def test_bench_raster_takes_width_x_height_and_a_side(capsys):
    records = bench_json(capsys, "--size", "96x64", "--size", "24", "--shading", "flat", "--no-gl")
    assert [(r["width"], r["height"]) for r in records] == [(96, 64), (24, 24)]
    assert main([*BENCH, "--size", "96x64", "--shading", "flat", "--no-gl"]) == 0
    assert "96x64" in capsys.readouterr().out


def test_bench_raster_takes_triangles_as_1e5(monkeypatch, capsys):
    seen = {}

    def fake(triangles, sizes, shadings, **kwargs):
        seen.update(triangles=triangles, sizes=sizes)
        return []

    monkeypatch.setattr("harness.bench.raster.bench_raster", fake)
    assert main(["bench", "raster", "--triangles", "1e5", "--triangles", "1e6", "--size", "1920x1080",
                 "--json"]) == 0
    assert seen == {"triangles": [100_000, 1_000_000], "sizes": [(1920, 1080)]}


@pytest.mark.parametrize(("size", "message"), [
    ("0", "--size: must be >= 1, got 0"),
    ("5000", "--size: must be <= 4096, got 5000"),
    ("96x0", "--size: expected WIDTHxHEIGHT with positive integers"),
    ("big", "--size: expected a side (e.g. 1024) or WIDTHxHEIGHT (e.g. 1920x1080), got 'big'"),
    ("1e3", "--size: expected a side (e.g. 1024) or WIDTHxHEIGHT"),
])
def test_bench_raster_refuses_a_bad_size_on_one_line(capsys, size, message):
    assert main([*BENCH, "--size", size]) == 2
    err = capsys.readouterr().err
    assert message in err and len(err.strip().splitlines()) == 1, err


def test_a_landscape_bench_image_frames_the_sphere_by_its_height():
    square, wide = bench_scene(1000, 64), bench_scene(1000, (128, 64))
    assert square.camera.fov == 45.0
    ours_square = render(square, shading="flat").aovs["object_id"] > 0
    ours_wide = render(wide, shading="flat").aovs["object_id"] > 0
    assert abs(int(ours_wide.sum()) - int(ours_square.sum())) <= 0.02 * ours_square.sum()
    assert not ours_wide[0].any() and not ours_wide[-1].any()  # the whole sphere is in view
