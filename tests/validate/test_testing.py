"""``harness.testing.assert_image_matches`` and the pytest plugin (``reference_image``, regeneration)."""

from __future__ import annotations

import importlib
import importlib.util
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
from validate_support import EXAMPLES, ROOT, SIZE

from harness import testing
from harness.export import export_scene
from harness.scene.catalog import resolve_scene, with_size

pytest_plugins = ["pytester"]


@pytest.fixture
def harness_settings(reference_cache, tmp_path):
    """The session's reference cache and a fresh maps folder; the previous settings restored afterwards."""
    previous = testing.configure(testing.Settings(cache_dir=reference_cache, maps_dir=tmp_path / "maps"))
    yield testing.settings()
    testing.configure(previous)


@pytest.fixture(scope="module")
def example_phong(tmp_path_factory) -> np.ndarray:
    """The independent example renderer's Phong image of specular_sphere at the tests' size."""
    spec = importlib.util.spec_from_file_location("numpy_renderer", EXAMPLES / "numpy_renderer.py")
    renderer = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(renderer)
    folder = tmp_path_factory.mktemp("export")
    scene_json = export_scene(with_size(resolve_scene("specular_sphere"), SIZE), folder)
    return renderer.render(renderer.Scene(scene_json), "phong")


def test_correct_image_passes_and_returns_the_verdict(harness_settings, example_phong):
    verdict = testing.assert_image_matches(example_phong, scene="specular_sphere", shading="phong", size=SIZE)
    assert verdict.passed and [c.key for c in verdict.checks] == ["rmse@interior", "rmse@highlight"]


def test_failure_message_has_the_table_the_diagnosis_and_the_maps(harness_settings, example_phong):
    with pytest.raises(AssertionError) as failure:
        testing.assert_image_matches(example_phong[:, ::-1], scene="specular_sphere", shading="phong",
                                     size=SIZE)
    message = str(failure.value)
    maps = harness_settings.maps_dir / "specular_sphere-phong"
    assert "mirrored left-right" in message and "rmse@interior" in message and str(maps) in message
    assert (maps / "test_vs_mesh_abs_error.png").is_file() and (maps / "reference_mesh.png").is_file()


def test_a_phong_image_claimed_as_gouraud_is_named_per_pixel_lighting(harness_settings, example_phong):
    """As ``harness validate``: the image's method is identified, and a mismatch is the diagnosis."""
    with pytest.raises(AssertionError, match="this renderer lights per pixel in its Gouraud mode"):
        testing.assert_image_matches(example_phong, scene="specular_sphere", shading="gouraud", size=SIZE)


def test_keyword_thresholds_name_metric_and_mask(harness_settings, example_phong):
    with pytest.raises(AssertionError, match=r"rmse@interior = .* is above the threshold 1e-12"):
        testing.assert_image_matches(example_phong, scene="specular_sphere", shading="phong", size=SIZE,
                                     rmse__interior=1e-12)
    with pytest.raises(ValueError, match="sharpness=1"):
        testing.assert_image_matches(example_phong, scene="specular_sphere", shading="phong", size=SIZE,
                                     sharpness=1)


def test_image_of_another_size_fails_naming_both_sizes(harness_settings, example_phong):
    with pytest.raises(AssertionError, match=f"the image is {SIZE[0]}×{SIZE[1]}, expected 160×120"):
        testing.assert_image_matches(example_phong, scene="specular_sphere", shading="phong")


def test_pyproject_registers_the_plugin_as_a_pytest11_entry_point():
    pyproject = tomllib.loads((ROOT / "pyproject.toml").read_text())
    target = pyproject["project"]["entry-points"]["pytest11"]["harness"]
    plugin = importlib.import_module(target)
    assert callable(plugin.pytest_addoption) and callable(plugin.reference_image)


INNER_TESTS = f"""
from harness.testing import assert_image_matches

SIZE = {SIZE}


def test_reference_is_lit(reference_image):
    assert reference_image("specular_sphere", size=SIZE).rgb.any()


def test_reference_matches_itself(reference_image):
    reference = reference_image("specular_sphere", size=SIZE)
    assert_image_matches(reference.rgb, scene="specular_sphere", shading="phong", size=SIZE)


def test_mirrored_reference_fails(reference_image):
    reference = reference_image("specular_sphere", size=SIZE)
    assert_image_matches(reference.rgb[:, ::-1], scene="specular_sphere", shading="phong", size=SIZE)
"""


@pytest.fixture
def cached_references(reference_cache, tmp_path) -> Path:
    """A cache folder holding specular_sphere's two references (copied from the session's cache)."""
    previous = testing.configure(testing.Settings(cache_dir=reference_cache))
    try:
        paths = [testing.reference_image("specular_sphere", geometry=g, size=SIZE).path
                 for g in ("mesh", "analytic")]
    finally:
        testing.configure(previous)
    cache = tmp_path / "cache"
    cache.mkdir()
    for path in paths:
        shutil.copy(path, cache)
    return cache


@pytest.fixture
def inner(pytester, monkeypatch):
    """Run the inner suite in a fresh process (Dr.Jit's native module survives no re-import, which an
    in-process run would do), with the plugin loaded explicitly whether installed or not."""
    monkeypatch.setenv("PYTEST_DISABLE_PLUGIN_AUTOLOAD", "1")
    pytester.makepyfile(test_inner=INNER_TESTS)

    def run(cache, *args):
        return pytester.runpytest_subprocess("-p", "harness.pytest_plugin", "--harness-cache", str(cache),
                                             *args)

    return run


def test_plugin_fixture_and_assertion_inside_a_test_suite(inner, cached_references):
    result = inner(cached_references)
    result.assert_outcomes(passed=2, failed=1)
    result.stdout.fnmatch_lines(["*test_mirrored_reference_fails*", "*mirrored left-right*",
                                 f"*reference, test and error maps: {cached_references}*"])


def test_regenerate_option_renders_cached_references_again(inner, cached_references):
    from harness.imageio import read_image, write_exr_image

    mesh = next(cached_references.glob("specular_sphere@mesh-*.exr"))
    _, aovs = read_image(mesh)
    write_exr_image(mesh, np.zeros((SIZE[1], SIZE[0], 3)), aovs)  # a valid but wrong (black) cached reference
    inner(cached_references, "-k", "lit").assert_outcomes(failed=1)
    inner(cached_references, "-k", "lit", "--harness-regenerate").assert_outcomes(passed=1)
    assert read_image(mesh)[0].any()
