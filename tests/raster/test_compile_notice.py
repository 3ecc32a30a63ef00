"""The first raster render after installing compiles numba's kernels for minutes: the command line says so in
one line first, and only then (the detection reads numba's cache index, which names the source it is for)."""

from __future__ import annotations

import importlib
import os
import subprocess
import sys
from pathlib import Path

from harness.cli import main
from harness.raster import compile as compile_kernels

#: The module (``harness.raster.render`` the attribute is the function of that name).
raster_render = importlib.import_module("harness.raster.render")

ROOT = Path(__file__).resolve().parents[2]
NOTICE = "compiling the rasterizer's kernels"


def test_an_empty_numba_cache_is_seen_as_kernels_to_compile(tmp_path):
    environment = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path), "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", "from harness.raster.render import kernels_cached; "
                           "print(kernels_cached())"], env=environment, capture_output=True, text=True, check=True)
    assert done.stdout == "False\n"


def test_compiled_kernels_are_seen_as_cached():
    compile_kernels()  # loads them from the cache when the raster tests already compiled them
    assert raster_render.kernels_cached()


def test_a_raster_render_prints_the_notice_only_when_the_kernels_are_not_cached(tmp_path, monkeypatch, capsys):
    argv = ["render", str(ROOT / "scenes" / "diffuse_sphere.toml"), "--backend", "raster", "--size", "8x6"]
    assert main([*argv, "--out", str(tmp_path / "warm.exr")]) == 0
    assert NOTICE not in capsys.readouterr().err
    monkeypatch.setattr(raster_render, "kernels_cached", lambda: False)
    assert main([*argv, "--out", str(tmp_path / "cold.exr")]) == 0
    err = capsys.readouterr().err
    assert err.count(NOTICE) == 1 and err.startswith("harness: compiling")
