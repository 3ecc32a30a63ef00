"""CLI conventions: one-line errors with exit status 2 and no output file for bad input."""

from __future__ import annotations

import subprocess
import sys

import pytest

from harness.cli import main


def _run(*args: str, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "harness.cli", *args], capture_output=True, text=True, cwd=cwd)


def test_bad_scene_is_one_line_exit_2_and_writes_nothing(tmp_path, scenes_dir):
    bad = tmp_path / "bad.toml"
    bad.write_text((scenes_dir / "specular_sphere.toml").read_text().replace("n = 60.0", "n = -3"))
    out = tmp_path / "img.exr"
    res = _run("render", str(bad), "--out", str(out))
    assert res.returncode == 2
    assert res.stderr == f"{bad}: materials.plastic.n: must be >= 0, got -3\n"
    assert "Traceback" not in res.stderr
    assert not out.exists() and not out.with_suffix(".png").exists()


def test_unknown_option_is_a_usage_error(capsys):
    assert main(["render", "x.toml", "--out", "y.exr", "--shading", "toon"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "invalid choice: 'toon'" in err


def test_missing_verb_is_a_usage_error(capsys):
    assert main([]) == 2
    assert "required" in capsys.readouterr().err


def test_verify_without_manifest_is_exit_2(tmp_path, capsys):
    assert main(["refs", "verify", str(tmp_path)]) == 2
    assert "no manifest" in capsys.readouterr().err


@pytest.mark.parametrize("suffix", [".png", ".tif"])
def test_render_output_must_be_exr(tmp_path, scenes_dir, suffix, capsys):
    assert main(["render", str(scenes_dir / "ambient_sphere.toml"), "--out", str(tmp_path / f"a{suffix}")]) == 2
    assert "--out: must end in .exr" in capsys.readouterr().err


def test_bench_plans_reports_minimal_over_full_per_backend(scenes_dir, capsys):
    import json

    assert main(["bench", "plans", str(scenes_dir / "diffuse_sphere.toml"), "--repeats", "1", "--size", "32x24",
                 "--json"]) == 0
    result = json.loads(capsys.readouterr().out)
    assert set(result["ratios"]) == {"mitsuba", "raster"}
    assert result["scenes"]["diffuse_sphere"]["mitsuba"]["plan"]["mono"] is True


def test_bench_plans_rejects_a_malformed_size(capsys):
    assert main(["bench", "plans", "--size", "big"]) == 2
    assert "--size: expected WIDTHxHEIGHT" in capsys.readouterr().err


def test_verify_of_a_build_interrupted_before_its_first_item_is_exit_1(tmp_path, capsys):
    """A build's traces (its lock, its items folder) and no finished item: an interrupted build (1), not a folder
    that holds no set (2)."""
    from harness.refs.lock import LOCK
    from harness.refs.manifest import ITEMS_DIR

    (tmp_path / ITEMS_DIR).mkdir()
    (tmp_path / LOCK).touch()
    assert main(["refs", "verify", str(tmp_path)]) == 1
    assert "the build was interrupted before any item finished" in capsys.readouterr().out
