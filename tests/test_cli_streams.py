"""Outputs and options that lied or were accepted silently: one line and exit status 2 for a closed or full
stdout (no traceback), strict JSON (no bare ``Infinity``), the frame's own time as ``render_s``, a threshold's
metric computed, a mode asked twice run once."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from harness.cli import main

ROOT = Path(__file__).resolve().parent.parent
HARNESS = [sys.executable, "-m", "harness.cli"]


def test_a_closed_standard_output_is_refused_in_one_line():
    done = subprocess.run([*HARNESS, "plan", "teapot"], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                          text=True, preexec_fn=lambda: __import__("os").close(1))
    assert done.returncode == 2
    assert done.stderr.splitlines() == ["harness: standard output is closed; give it a file or /dev/null"]


def test_a_full_standard_output_is_reported_in_one_line():
    for verb in (["plan", "teapot"], ["plan", "teapot", "--json"]):
        with open("/dev/full", "w") as full:
            done = subprocess.run([*HARNESS, *verb], stdout=full, stderr=subprocess.PIPE, text=True)
        assert done.returncode == 2, verb
        assert done.stderr.splitlines() == ["harness: cannot write to standard output: No space left on device"]


def test_json_on_standard_output_is_strict(tmp_path, capsys):
    image = tmp_path / "image.npy"
    np.save(image, np.full((8, 8, 3), 0.5, dtype=np.float32))
    assert main(["compare", str(image), str(image), "--metric", "psnr", "--json"]) == 0

    def refuse(constant):
        raise AssertionError(f"not JSON: {constant}")

    report = json.loads(capsys.readouterr().out, parse_constant=refuse)
    assert report  # identical images: PSNR is infinite, written as null


def test_a_raster_renders_time_is_its_frames_total_not_the_sum_of_stages_and_total(tmp_path, capsys, monkeypatch):
    import harness.raster as raster

    real = raster.render

    def timed(*args, **kwargs):
        result = real(*args, **kwargs)
        result.timings.clear()
        result.timings.update(transform=1.0, raster=2.0, total=3.0)
        return result

    monkeypatch.setattr(raster, "render", timed)
    out = tmp_path / "frame.exr"
    assert main(["render", "ambient_sphere", "--backend", "raster", "--size", "16x12", "--out", str(out),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["render_s"] == 3.0


def test_a_thresholds_metric_is_computed_even_where_metric_does_not_list_it(tmp_path, capsys):
    image = tmp_path / "image.npy"
    np.save(image, np.full((8, 8, 3), 0.5, dtype=np.float32))
    assert main(["compare", str(image), str(image), "--metric", "rmse", "--fail-above", "max_abs=0.1",
                 "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["failures"] == [] and report["masks"]["all"]["max_abs"] == 0.0


def test_a_shading_mode_asked_twice_is_validated_once(tmp_path):
    from harness.validate import validate

    renderer = (f"{sys.executable} {ROOT / 'examples' / 'numpy_renderer.py'} {{scene}} {{out}} "
                f"--shading {{shading}}")
    cases = validate(renderer, ["ambient_sphere"], shadings=["phong", "phong"], out_dir=tmp_path / "v",
                     size=(16, 12), output_format="npy", cache_dir=tmp_path / "cache")
    assert [(c.scene, c.shading) for c in cases] == [("ambient_sphere", "phong")]
