"""`harness compare`: JSON per mask, thresholds -> exit 1, mismatched inputs -> exit 2 in one line."""

from __future__ import annotations

import json

import numpy as np
import pytest

from harness.cli import main
from harness.imageio import write_exr_image


@pytest.fixture
def pair(tmp_path):
    rng = np.random.default_rng(1)
    ref = rng.uniform(0.2, 0.8, size=(12, 16, 3)).astype(np.float32)
    ids = np.zeros((12, 16), np.float32)
    ids[3:9, 4:12] = 1
    test = ref + 0.01
    write_exr_image(tmp_path / "ref.exr", ref, {"object_id": ids})
    write_exr_image(tmp_path / "test.exr", test)
    return tmp_path / "ref.exr", tmp_path / "test.exr"


def test_json_has_metric_keys_per_mask_with_counts(pair, capsys):
    assert main(["compare", str(pair[0]), str(pair[1]), "--json", "--metric", "rmse", "--metric", "max_abs"]) == 0
    out = json.loads(capsys.readouterr().out)
    masks = out["masks"]
    assert set(masks) >= {"all", "covered", "background", "silhouette_band", "interior"}
    assert masks["all"]["count"] == 12 * 16 and masks["covered"]["count"] == 48
    assert masks["all"]["rmse"] == pytest.approx(0.01, rel=1e-4)
    assert masks["interior"]["max_abs"] == pytest.approx(0.01, rel=1e-4)


def test_threshold_exceeded_exits_1_and_names_it(pair, capsys):
    assert main(["compare", str(pair[0]), str(pair[1]), "--fail-above", "rmse=0.001"]) == 1
    err = capsys.readouterr().err
    assert err.startswith("FAIL rmse@all = 0.0099") and "is above the threshold 0.001" in err


def test_threshold_met_exits_0(pair):
    assert main(["compare", str(pair[0]), str(pair[1]), "--fail-above", "rmse@interior=0.02"]) == 0


def test_psnr_threshold_fails_when_below(pair, capsys):
    assert main(["compare", str(pair[0]), str(pair[1]), "--fail-above", "psnr=80"]) == 1
    assert "below the threshold 80" in capsys.readouterr().err


def test_size_mismatch_is_one_line_exit_2(pair, tmp_path, capsys):
    write_exr_image(tmp_path / "small.exr", np.zeros((6, 8, 3), np.float32))
    assert main(["compare", str(pair[0]), str(tmp_path / "small.exr")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is 8x6, reference" in err


def test_nan_in_test_image_is_exit_2(pair, tmp_path, capsys):
    img = np.full((12, 16, 3), 0.5, np.float32)
    img[2, 3, 1] = np.nan
    write_exr_image(tmp_path / "nan.exr", img)
    assert main(["compare", str(pair[0]), str(tmp_path / "nan.exr")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and ("NaN" in err or "finite" in err)


def test_error_maps_are_written_on_request(pair, tmp_path):
    out = tmp_path / "maps"
    assert main(["compare", str(pair[0]), str(pair[1]), "--error-maps", str(out), "--metric", "rmse"]) == 0
    assert {p.suffix for p in out.iterdir()} == {".exr", ".png"}


@pytest.mark.parametrize("arg", ["rmse", "bogus=1", "rmse=abc"])
def test_malformed_threshold_is_usage_error(pair, arg, capsys):
    assert main(["compare", str(pair[0]), str(pair[1]), "--fail-above", arg]) == 2
    assert "--fail-above" in capsys.readouterr().err


def test_hdr_flip_states_the_exposure_range_it_used_and_its_pixels(tmp_path, capsys):
    ref = np.zeros((12, 16, 3), np.float32)
    ref[3:9, 4:12] = np.random.default_rng(2).uniform(0.1, 2.0, size=(6, 8, 3))  # 48 lit pixels on black
    write_exr_image(tmp_path / "ref.exr", ref)
    write_exr_image(tmp_path / "test.exr", ref * 1.1)
    assert main(["compare", str(tmp_path / "ref.exr"), str(tmp_path / "test.exr"), "--metric", "flip_hdr",
                 "--json"]) == 0
    stated = json.loads(capsys.readouterr().out)["flip_hdr_exposures"]
    assert stated["pixels"] == 48 and 0 < stated["stopExposure"] - stated["startExposure"] < 8
    assert main(["compare", str(tmp_path / "ref.exr"), str(tmp_path / "test.exr"), "--metric", "flip_hdr"]) == 0
    assert "from the 48 pixels of" in capsys.readouterr().out
