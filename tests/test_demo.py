"""`harness demo` end to end: the real report opens cleanly in headless Chromium, and a rerun reuses
the reference set."""

from __future__ import annotations

import json
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest
from environment_support import require_browser
from PIL import Image

from harness.report.screenshot import headless_chromium

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def demo(tmp_path_factory):
    from harness.demo import run_demo

    out = tmp_path_factory.mktemp("demo")
    reports = []
    summary = run_demo(out, progress=lambda stage, done, total: reports.append((stage, done, total)))
    return out, summary, reports


def test_demo_writes_report_summary_and_every_shading_of_every_canonical_scene(demo):
    from harness.scene.catalog import CANONICAL_SCENES

    out, summary, _ = demo
    assert Path(summary["report"]) == out / "index.html"
    assert json.loads((out / "summary.json").read_text())["rows"] == summary["rows"]
    for scene in CANONICAL_SCENES:
        for shading in ("flat", "gouraud", "phong"):
            assert (out / "renders" / scene / f"{shading}.exr").is_file()
    rows = {(r[0], r[1]): r for r in summary["rows"]}
    # Phong shading of a planar floor is exact; Gouraud's interpolated intensities are not (the seed's point).
    assert rows[("spot_floor", "phong")][3] < 1e-5 < rows[("spot_floor", "gouraud")][3]


def test_every_stage_reports_its_progress_from_start_to_end(demo):
    _, summary, reports = demo
    last = {}
    for stage, done, total in reports:
        assert 0 <= done <= total and done >= last.get(stage, (0, 0))[0]
        last[stage] = (done, total)
    assert list(last) == list(summary["stage_seconds"])  # each timed stage reported, in order
    assert all(done == total for done, total in last.values())


def test_rerun_reuses_the_reference_set(demo):
    from harness import refs
    from harness.scene.catalog import canonical_scene_paths

    out, _, _ = demo
    events = []
    items = refs.reference_items([str(p) for p in canonical_scene_paths()], geometries=("analytic", "mesh"))
    refs.build(items, out / "reference", progress=lambda event, *a: events.append(event))
    assert events == ["skip"] * len(items)


def test_demo_report_loads_in_chromium_with_every_image_and_link(demo, tmp_path):
    require_browser()
    out, _, _ = demo
    with headless_chromium(tmp_path / "profile") as driver:
        driver.get((out / "index.html").as_uri())
        severe = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        images = driver.execute_script(
            "return Array.from(document.images, i => [i.getAttribute('src'), i.complete, i.naturalWidth])")
        links = driver.execute_script("return Array.from(document.links, a => a.getAttribute('href'))")
        ids = set(driver.execute_script("return Array.from(document.querySelectorAll('[id]'), e => e.id)"))
        driver.save_screenshot(str(tmp_path / "demo.png"))
    assert severe == []
    assert len(images) >= 8 * 7  # per scene: reference, 3 renders, 3 heat maps; plus the analysis figures
    for source, complete, width in images:
        assert complete and width > 0, source
    for link in links:
        if link.startswith("#"):
            assert link[1:] in ids, link
        else:
            assert (out / unquote(urlsplit(link).path)).is_file(), link
    shot = np.asarray(Image.open(tmp_path / "demo.png").convert("RGB"))
    assert len(np.unique(shot.reshape(-1, 3), axis=0)) > 64


def test_the_report_names_each_materials_specular_model():
    from harness.demo import SPECULAR_TERMS, _materials_line
    from harness.scene.catalog import resolve_scene
    from harness.vocabulary import SPECULAR_MODELS

    assert set(SPECULAR_TERMS) == set(SPECULAR_MODELS)
    assert _materials_line(resolve_scene("blinn_sphere")) == "Materials: plastic (Blinn-Phong (N·H)ⁿ, n = 240)."
    assert _materials_line(resolve_scene("specular_sphere")) == "Materials: plastic (Phong (R·V)ⁿ, n = 60)."
