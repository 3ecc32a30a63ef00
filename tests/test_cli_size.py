"""``--size WxH`` and ``--scale F`` on render, refs build, demo and artefacts: each renders at that resolution,
keeps the field of view along the width, and records the resolution in what it writes. Bad values and the two
flags together are refused in tests/test_cli_bad_inputs.py (one line, exit 2, nothing written).

Every canonical scene is 160 x 120, so ``--scale 0.2`` gives 32 x 24, the size ``--size 32x24`` asks for.
"""

from __future__ import annotations

import json
import math

import pytest

from harness.cli import main
from harness.errors import ParameterError
from harness.imageio import read_exr, read_exr_metadata
from harness.scene.catalog import resized, resolve_scene, scaled_size, with_scale, with_size

#: (width, height) of every test here: a render takes milliseconds.
SIZE = (32, 24)
SIZE_ARG = f"{SIZE[0]}x{SIZE[1]}"
SCALE_ARG = "0.2"  # 160 x 120 -> 32 x 24


def run_ok(capsys, *argv) -> tuple[str, str]:
    """``harness ARGV`` in this process: exit 0; returns (stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 0, f"harness {' '.join(map(str, argv))}: exit {code}\n{err}"
    return out, err


# -- the library: with_scale beside with_size ----------------------------------------------------------------

def test_with_scale_multiplies_the_scenes_own_size_and_keeps_the_field_of_view():
    scene = resolve_scene("specular_sphere")
    scaled = with_scale(scene, 0.2)
    assert (scaled.camera.width, scaled.camera.height) == SIZE
    assert scaled.camera.fov == scene.camera.fov
    assert scaled.content_hash() == with_size(scene, SIZE).content_hash()  # the same scene as --size gives
    assert with_scale(scene, None) is scene


@pytest.mark.parametrize(("own", "factor", "expected"), [
    ((5, 3), 0.5, (3, 2)),        # 2.5 and 1.5: halves round up
    ((160, 120), 0.3, (48, 36)),  # 48.000000000000004 is 48
    ((160, 120), 1e-6, (1, 1)),   # never below one pixel
    ((7, 5), 3, (21, 15)),        # an integer factor
])
def test_scaled_size_rounds_each_side_to_the_nearest_integer_and_at_least_one(own, factor, expected):
    assert scaled_size(with_size(resolve_scene("diffuse_sphere"), own), factor) == expected


@pytest.mark.parametrize("factor", [0, -1.5, math.nan, math.inf, True, "2"])
def test_with_scale_refuses_a_factor_that_is_not_a_finite_positive_number_naming_scale(factor):
    with pytest.raises(ParameterError) as error:
        with_scale(resolve_scene("diffuse_sphere"), factor)
    assert error.value.parameter == "scale"


@pytest.mark.parametrize(("factor", "reason"), [
    (200, "width must be <= 16384, got 32000"),
    (1e308, "width must be <= 16384, got inf"),
    (30, "4800 x 3600 = 17280000 pixels; at most 16777216"),  # the same reason as --size 4800x3600
])
def test_with_scale_beyond_the_caps_gives_the_caps_reason_naming_scale(factor, reason):
    with pytest.raises(ParameterError) as error:
        with_scale(resolve_scene("diffuse_sphere"), factor)
    assert error.value.parameter == "scale" and reason in str(error.value)


def test_resized_takes_a_size_or_a_scale_but_not_both():
    scene = resolve_scene("diffuse_sphere")
    assert resized(scene) is scene
    assert resized(scene, size=SIZE).camera.width == resized(scene, scale=0.2).camera.width == SIZE[0]
    with pytest.raises(ParameterError) as error:
        resized(scene, size=SIZE, scale=0.2)
    assert error.value.parameter == "scale"


# -- harness render ------------------------------------------------------------------------------------------

@pytest.mark.parametrize("backend", ["mitsuba", "raster"])
@pytest.mark.parametrize("option", [["--size", SIZE_ARG], ["--scale", SCALE_ARG]], ids=["size", "scale"])
def test_render_writes_the_resolution_asked_for_and_records_it(tmp_path, capsys, backend, option):
    out = tmp_path / "image.exr"
    printed, _ = run_ok(capsys, "render", "specular_sphere", "--backend", backend, *option, "--out", out, "--json")
    info = json.loads(printed)
    assert read_exr(out)["R"].shape == SIZE[::-1]
    metadata = read_exr_metadata(out)
    assert (int(metadata["width"]), int(metadata["height"])) == (info["width"], info["height"]) == SIZE
    # The scene hash is the hash of the scene as rendered, at that size, as reference sets and validate use it.
    assert metadata["scene_hash"] == info["scene_hash"] == with_size(resolve_scene("specular_sphere"),
                                                                     SIZE).content_hash()
    assert info.get("scale") == (0.2 if option[0] == "--scale" else None)


# -- harness refs build / verify -----------------------------------------------------------------------------

@pytest.mark.parametrize("option", [["--size", SIZE_ARG], ["--scale", SCALE_ARG]], ids=["size", "scale"])
def test_refs_build_at_a_size_records_it_and_the_set_verifies(tmp_path, capsys, option):
    out = tmp_path / "set"
    printed, _ = run_ok(capsys, "refs", "build", "specular_sphere", "--geometry", "analytic", *option, "--out", out,
                        "--json")
    assert json.loads(printed)["sizes"] == {"specular_sphere": list(SIZE)}
    record = json.loads((out / "manifest.json").read_text())["items"]["specular_sphere"]
    assert (record["width"], record["height"]) == SIZE and record["item"]["size"] == list(SIZE)
    assert record["scene_hash"] == with_size(resolve_scene("specular_sphere"), SIZE).content_hash()
    assert read_exr(out / "specular_sphere.exr")["R"].shape == SIZE[::-1]
    # verify loads the scene file and applies the recorded size before comparing the hash (and rendering again).
    printed, _ = run_ok(capsys, "refs", "verify", out, "--render", "--json")
    assert json.loads(printed)["problems"] == []


def test_refs_build_resumes_a_set_at_its_size_and_renders_it_again_at_another(tmp_path, capsys):
    out = tmp_path / "set"
    build = ["refs", "build", "specular_sphere", "--geometry", "analytic", "--out", out]
    run_ok(capsys, *build, "--size", SIZE_ARG)
    record = out / ".items" / "specular_sphere.json"
    before = record.stat().st_mtime_ns
    run_ok(capsys, *build, "--scale", SCALE_ARG)  # the same 32 x 24: kept
    assert record.stat().st_mtime_ns == before
    run_ok(capsys, *build, "--size", "16x12")  # another size: rendered again, as for an edited scene
    assert record.stat().st_mtime_ns != before
    assert read_exr(out / "specular_sphere.exr")["R"].shape == (12, 16)
    printed, _ = run_ok(capsys, "refs", "verify", out, "--json")
    assert json.loads(printed)["problems"] == []


# -- harness artefacts ---------------------------------------------------------------------------------------

@pytest.mark.parametrize("option", [["--size", SIZE_ARG], ["--scale", SCALE_ARG]], ids=["size", "scale"])
def test_artefacts_analyse_the_resolution_asked_for_and_record_it(tmp_path, capsys, option):
    from harness.scene.catalog import scene_path

    out = tmp_path / "art"
    # The smallest highlight sweep: one orientation, one tessellation, one exponent.
    run_ok(capsys, "artefacts", "specular_sphere", *option, "--out", out, "--orientations", "1", "--tessellation",
           "8", "--exponent", "30", "--no-study", "--json")
    saved = json.loads((out / "artefacts.json").read_text())
    assert (saved["width"], saved["height"]) == SIZE
    assert not saved["scene_file"].startswith("/")
    assert (out / saved["scene_file"]).samefile(scene_path("specular_sphere"))
