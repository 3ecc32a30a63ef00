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
from selenium.webdriver.support.ui import WebDriverWait

from harness.cli import main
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
        viewers = driver.execute_script("return Object.keys(window.harnessViewers)")
        for key in viewers:  # each loads its data when scrolled into view
            driver.execute_script(f"harnessViewers[{key!r}].root.scrollIntoView()")
            WebDriverWait(driver, 30).until(lambda d, key=key: d.execute_script(
                f"return harnessViewers[{key!r}].root.dataset.state") in ("ready", "failed"))
        states = driver.execute_script(
            "return Object.values(window.harnessViewers).map(v => v.root.dataset.state)")
        driver.execute_script("window.scrollTo(0, 0)")
        severe = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
        images = driver.execute_script(
            "return Array.from(document.images, i => [i.getAttribute('src'), i.complete, i.naturalWidth])")
        links = driver.execute_script("return Array.from(document.links, a => a.getAttribute('href'))")
        ids = set(driver.execute_script("return Array.from(document.querySelectorAll('[id]'), e => e.id)"))
        driver.save_screenshot(str(tmp_path / "demo.png"))
    assert severe == []
    assert len(viewers) == 8 and states == ["ready"] * 8  # one viewer per canonical scene, every one working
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


def test_the_summary_says_what_its_frame_time_is(demo):
    from harness.demo.renders import FRAME_REPEATS
    from harness.report.labels import FRAME_COLUMN

    out, summary, _ = demo
    assert summary["columns"][-1] == FRAME_COLUMN
    assert summary["frame_time"].startswith(f"median of {FRAME_REPEATS} colour-only frames")
    assert summary["frame_time"] in (out / "index.html").read_text()


# -- --size and --scale ----------------------------------------------------------------------------------------

#: The scenes of the resized demos: the two that the artefact analyses need.
RESIZED_SCENES = ("specular_sphere", "mach_cylinder")


@pytest.fixture(scope="module")
def resized_demos(tmp_path_factory):
    """``harness demo --size 32x24``, then ``--scale 0.25`` (40 x 30) into the same folder: (folder, per run its
    summary.json, the modification times of its reference records, and :func:`_resolutions_written`).

    What is tested is the path of the scenes' size, so the rest is cut down: two scenes (those the artefact
    analyses need), a trimmed highlight sweep without the scene-independent flat study, and the stages that
    measure at their own resolutions (sweep, render plans, stability, inverse study) stubbed.
    """
    from harness.analysis import run as analysis_run
    from harness.demo import artefacts, inverse, plans, stability, sweep
    from harness.refs import ITEMS_DIR
    from harness.scene import catalog

    out = tmp_path_factory.mktemp("resized-demo")
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(catalog, "canonical_scene_paths", lambda: [catalog.SCENES_DIR / f"{name}.toml"
                                                                 for name in RESIZED_SCENES])
        for module, name in ((sweep, "run_short_sweep"), (plans, "run_plans")):
            patch.setattr(module, name, lambda *args: None)
        for module, name, anchor in ((sweep, "sweep_section", "speed-accuracy"),
                                     (plans, "plans_section", "render-plans"),
                                     (stability, "run_stability_section", "stability"),
                                     (inverse, "run_inverse_section", "inverse")):
            patch.setattr(module, name, lambda *args, anchor=anchor: {"id": anchor, "title": anchor, "text": "stub"})
        patch.setattr(artefacts, "DEMO_TESSELLATIONS", (8,))
        patch.setattr(artefacts, "DEMO_EXPONENTS", (30.0,))
        patch.setattr(artefacts, "DEMO_ORIENTATIONS", 1)
        real = analysis_run.run_artefacts
        patch.setattr(analysis_run, "run_artefacts", lambda *args, **kwargs: real(*args, **{**kwargs, "study": False}))
        runs = []
        for option in (["--size", "32x24"], ["--scale", "0.25"]):
            assert main(["demo", *option, "--out", str(out), "--json"]) == 0
            times = {p.name: p.stat().st_mtime_ns for p in (out / "reference" / ITEMS_DIR).glob("*.json")}
            runs.append((json.loads((out / "summary.json").read_text()), times, _resolutions_written(out)))
    return out, runs


def _resolutions_written(out) -> dict[str, tuple[int, int]]:
    """(width, height) of each reference, raster render and artefact analysis of the demo in ``out``, and
    ``(0, 0)`` for "verify" if the reference set does not verify."""
    from harness import refs
    from harness.imageio import read_exr

    found = {}
    for scene in RESIZED_SCENES:
        images = [f"reference/{scene}.exr", f"reference/{scene}@mesh.exr",
                  *(f"renders/{scene}/{shading}.exr" for shading in ("flat", "gouraud", "phong"))]
        for name in images:
            height, width = read_exr(out / name)["R"].shape
            found[name] = (width, height)
        saved = json.loads((out / "artefacts" / scene / "artefacts.json").read_text())
        found[f"artefacts/{scene}"] = (saved["width"], saved["height"])
    if refs.verify(out / "reference")[1]:
        found["verify"] = (0, 0)
    return found


def test_demo_at_a_size_renders_the_scenes_at_it_and_records_it(resized_demos):
    _, runs = resized_demos
    first, _, written = runs[0]
    assert set(written.values()) == {(32, 24)}
    assert first["resolution"] == {"size": [32, 24], "scale": None, "scenes": dict.fromkeys(RESIZED_SCENES, [32, 24])}
    assert first["report"] == "index.html"  # relative to the demo's folder


def test_demo_at_a_scale_renders_fresh_references_over_a_set_of_another_size_and_records_it(resized_demos):
    out, runs = resized_demos
    (_, first_times, _), (second, second_times, written) = runs
    assert set(written.values()) == {(40, 30)}
    assert second["resolution"] == {"size": None, "scale": 0.25, "scenes": dict.fromkeys(RESIZED_SCENES, [40, 30])}
    assert set(second_times) == set(first_times)
    assert all(second_times[name] != first_times[name] for name in first_times)  # every item rendered again
    report = (out / "index.html").read_text()
    assert "0.25 times its own resolution: 40×30 pixels" in report and "Rendered at 40×30 pixels" in report


def test_demo_viewers_load_and_read_out_the_reference_exr(resized_demos, tmp_path):
    """Every scene of the (resized) demo has a viewer that loads from file:// without error, and its readout at
    a pixel of the object is the reference EXR's colour and AOVs there, and the Phong render's colour, to the
    float16 precision of the viewer's data (5 significant digits shown)."""
    require_browser()
    from harness.imageio import read_image

    out, _ = resized_demos
    scene = RESIZED_SCENES[0]
    reference, aovs = read_image(out / "reference" / f"{scene}.exr")
    phong, _ = read_image(out / "renders" / scene / "phong.exr")
    y, x = (int(v) for v in np.argwhere(aovs["object_id"] > 0)[0])
    with headless_chromium(tmp_path / "profile") as driver:
        driver.get((out / "index.html").as_uri())
        for key in RESIZED_SCENES:
            driver.execute_script(f"harnessViewers[{key!r}].root.scrollIntoView()")
            WebDriverWait(driver, 30).until(
                lambda d, key=key: d.execute_script(f"return harnessViewers[{key!r}].root.dataset.state") == "ready")
        driver.execute_script(
            f"const v = harnessViewers[{scene!r}]; v.root.scrollIntoView(); const p = v.clientPoint({x}, {y});"
            "v.canvas.dispatchEvent(new MouseEvent('mousemove', {clientX: p.clientX, clientY: p.clientY}))")
        rows = dict(driver.execute_script(
            f"return Array.from(harnessViewers[{scene!r}].readout.querySelectorAll('tr'), "
            "r => [r.dataset.row, r.cells[1].textContent])"))
        severe = [e["message"] for e in driver.get_log("browser") if e["level"] == "SEVERE"]
    assert severe == []
    assert rows["pixel"] == f"{x}, {y}"

    def shown(row: str) -> list[float]:
        return [float(v) for v in rows[row].split()]

    np.testing.assert_allclose(shown("layer:reference"), reference[y, x].astype(np.float16), rtol=5e-5)
    np.testing.assert_allclose(shown("layer:phong"), phong[y, x].astype(np.float16), rtol=5e-5)
    np.testing.assert_allclose(shown("aov:depth"), [np.float16(aovs["depth"][y, x])], rtol=5e-5)
    normal = [aovs[f"normal.{c}"][y, x] for c in "XYZ"]
    np.testing.assert_allclose(shown("aov:normal"), np.float16(normal), rtol=5e-5, atol=1e-7)
    assert "covered" in rows["masks"].split(", ")


def test_a_reference_set_that_does_not_verify_is_one_located_error(tmp_path, monkeypatch):
    from harness import refs
    from harness.demo import references
    from harness.demo.stages import Stages
    from harness.errors import UserError

    monkeypatch.setattr(refs, "build", lambda items, out, progress=None: {})
    monkeypatch.setattr(refs, "verify", lambda out: ({}, [refs.Problem("items/teapot.json", "changed", "edited")]))
    with pytest.raises(UserError, match=r"reference: the reference set does not verify .* items/teapot.json: changed"):
        references.build_references(tmp_path, ["scenes/teapot.toml"], Stages())
