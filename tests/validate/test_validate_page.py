"""The page of a validate run (``index.html`` beside ``validate.json``): a row per case, each failing case's
diagnosis, and in headless Chromium from file:// every viewer loads without error, every link resolves and a
failing case's viewer shows and reads out the renderer's very values."""

from __future__ import annotations

import html
import re
import sys
from pathlib import Path
from urllib.parse import unquote

import numpy as np
import pytest
from environment_support import require_browser
from validate_support import EXAMPLES, by_shading, run_validate

from harness.imageio import read_image, srgb_encode

#: A renderer whose every mode renders Phong: its Phong case passes, its Gouraud case is identified as Phong
#: ("asked for gouraud; matches phong … far better than gouraud …") and fails.
ALWAYS_PHONG = f"""
import runpy, sys
sys.argv = [{str(EXAMPLES / 'numpy_renderer.py')!r}, sys.argv[1], sys.argv[2], "--shading", "phong"]
runpy.run_path(sys.argv[0], run_name="__main__")
"""
#: Loading takes milliseconds; the wait only bounds a hang (the tests time nothing).
LOAD_WAIT_S = 30
#: The viewer stores float16 (10-bit mantissa) and its readout shows 5 significant digits of it.
FLOAT16_RTOL = 2.0**-10
#: The canvas shows the 8-bit sRGB code of the float16 value: within one code of ours.
CANVAS_CODES = 1


@pytest.fixture(scope="module")
def page_run(tmp_path_factory, reference_cache):
    """A run with a passing (phong) and a failing (gouraud) case: (validate.json, the output folder)."""
    out = tmp_path_factory.mktemp("page")
    script = out.parent / f"{out.name}-always-phong.py"
    script.write_text(ALWAYS_PHONG)
    status, result = run_validate(out, reference_cache, f"{{python}} {script} {{scene}} {{out}} {{shading}}",
                                  "--output-format", "npy", "--shading", "gouraud", "--shading", "phong")
    assert status == 1
    return result, out


def summary_rows(page: str) -> list[str]:
    summary = re.search(r'<section id="summary">(.*?)</section>', page, re.S).group(1)
    return re.findall(r"<tr>(.*?)</tr>", summary.split("<tbody>")[1], re.S)


def test_page_has_a_row_per_case_and_the_diagnosis_of_the_failing_case(page_run):
    result, out = page_run
    page = (out / "index.html").read_text()
    cases = by_shading(result)
    assert cases["phong"]["passed"] and not cases["gouraud"]["passed"]
    rows = summary_rows(page)
    assert len(rows) == 2
    gouraud = next(row for row in rows if "specular_sphere gouraud" in row)
    assert "FAIL" in gouraud and html.escape(cases["gouraud"]["diagnosis"]) in gouraud
    assert "asked for gouraud; matches phong" in cases["gouraud"]["diagnosis"]
    assert "PASS" in next(row for row in rows if "specular_sphere phong" in row)


def test_failing_case_viewer_has_the_renderer_and_our_renders_of_both_methods_contrasted(page_run):
    _, out = page_run
    page = (out / "index.html").read_text()
    viewer = re.search(r'<div class="viewer" data-viewer="specular_sphere-gouraud".*?</select>', page, re.S).group(0)
    labels = re.findall(r'<option value="([^"]*)"', viewer)
    assert labels[0].startswith("reference (mesh") and "renderer" in labels
    ours = [label for label in labels if label.startswith("ours: ")]
    assert [label.split(": ", 1)[1].split(",")[0] for label in ours] == ["phong", "gouraud"]
    controls = re.search(r'<div class="viewer" data-viewer="specular_sphere-gouraud".*?viewer-canvas', page, re.S)
    assert 'value="map:flip"' in controls.group(0)  # FLIP of the renderer's image and ours against the reference


@pytest.fixture(scope="module")
def browser(page_run, tmp_path_factory):
    require_browser()
    from harness.report.screenshot import headless_chromium

    _, out = page_run
    with headless_chromium(tmp_path_factory.mktemp("profile")) as driver:
        driver.get((out / "index.html").as_uri())
        yield driver


def viewer(key: str) -> str:
    return f"window.harnessViewers[{key!r}]"


def show(driver, key: str) -> None:
    from selenium.webdriver.support.ui import WebDriverWait

    def state(d) -> str:
        return d.execute_script(f"return {viewer(key)}.root.dataset.state")

    driver.execute_script(f"{viewer(key)}.root.scrollIntoView()")
    WebDriverWait(driver, LOAD_WAIT_S).until(lambda d: state(d) not in ("pending", "loading"))
    assert state(driver) == "ready"


def test_page_loads_from_file_with_every_viewer_and_no_console_error(browser, page_run):
    result, _ = page_run
    keys = browser.execute_script("return Object.keys(window.harnessViewers)")
    assert sorted(keys) == sorted(f"specular_sphere-{case['shading']}" for case in result["cases"])
    for key in keys:
        show(browser, key)
    assert [e["message"] for e in browser.get_log("browser") if e["level"] == "SEVERE"] == []


def test_every_link_of_the_page_resolves(browser, page_run):
    _, out = page_run
    links = browser.execute_script("return Array.from(document.links, a => a.getAttribute('href'))")
    ids = set(browser.execute_script("return Array.from(document.querySelectorAll('[id]'), e => e.id)"))
    sources = browser.execute_script(
        "return Array.from(document.querySelectorAll('[src]'), e => e.getAttribute('src'))")
    assert any(link == "#scene-specular-sphere-gouraud" for link in links)
    for link in links + sources:
        if link.startswith("#"):
            assert link[1:] in ids, link
        else:
            assert (out / unquote(link)).is_file(), link


def telling_pixel(image: np.ndarray, ours: np.ndarray) -> tuple[int, int]:
    """(x, y) where the renderer's image differs most from ours and is lit below 1 (the canvas does not clip it):
    a readout or canvas of another layer than the renderer's is far off there."""
    difference = np.abs(image - ours).max(axis=-1)
    difference[(image.max(axis=-1) > 0.95) | (image.min(axis=-1) < 0.05)] = 0
    y, x = np.unravel_index(np.argmax(difference), difference.shape)
    assert difference[y, x] > 0.05, difference[y, x]
    return int(x), int(y)


def test_failing_case_section_shows_its_diagnosis_and_its_viewer_the_renderers_values(browser, page_run):
    result, out = page_run
    case = by_shading(result)["gouraud"]
    key = "specular_sphere-gouraud"
    section = browser.execute_script("return document.getElementById('scene-specular-sphere-gouraud').textContent")
    assert case["diagnosis"] in " ".join(section.split())
    show(browser, key)
    image, _ = read_image(out / case["output"])
    ours, _ = read_image(out / case["case_dir"] / "ours.exr")  # our Gouraud image: far from the renderer's Phong
    x, y = telling_pixel(image, ours)
    expected = image[y, x].astype(np.float16).astype(np.float64)
    # B is the renderer's image: shown alone, the canvas has its sRGB codes there.
    assert browser.execute_script(f"return {viewer(key)}.controls.b.value") == "renderer"
    browser.execute_script(f"const c = {viewer(key)}.controls.mode; c.value = 'b';"
                           "c.dispatchEvent(new Event('change'))")
    shown = browser.execute_script(f"return {viewer(key)}.shown(arguments[0], arguments[1])", x, y)
    np.testing.assert_allclose(shown[:3], np.round(255 * srgb_encode(np.clip(expected, 0, 1))), atol=CANVAS_CODES)
    browser.execute_script(
        f"const v = {viewer(key)}, p = v.clientPoint(arguments[0], arguments[1]);"
        "v.canvas.dispatchEvent(new MouseEvent('mousemove', {clientX: p.clientX, clientY: p.clientY, bubbles: true}))",
        x, y)
    rows = dict(browser.execute_script(
        f"return Array.from({viewer(key)}.readout.querySelectorAll('tr'), "
        "r => [r.dataset.row, r.cells[1].textContent])"))
    assert rows["pixel"] == f"{x}, {y}"
    readout = np.array([float(v) for v in rows["layer:renderer"].split()])
    np.testing.assert_allclose(readout, image[y, x], rtol=FLOAT16_RTOL)


def test_page_is_written_beside_validate_json_even_for_a_crashing_renderer(validate_cli, tmp_path):
    """A case without an image has its row and section, and no viewer."""
    crash = tmp_path / "crash.py"
    crash.write_text("import sys\nsys.exit('boom')\n")
    status, result = validate_cli(f"{sys.executable} {crash} {{out}}", "--shading", "phong")
    out = Path(tmp_path / "validate")
    page = (out / "index.html").read_text()
    (case,) = result["cases"]
    assert status == 1 and len(summary_rows(page)) == 1
    assert html.escape(case["diagnosis"]) in page and 'class="viewer"' not in page


#: A renderer that casts no shadow: the numpy renderer on the scene with every light's ``shadows`` off.
NO_SHADOWS = f"""
import json, pathlib, runpy, sys
scene = pathlib.Path(sys.argv[1])
data = json.loads(scene.read_text())
for light in data["lights"]:
    light["shadows"] = False
unshadowed = scene.with_name("scene-without-shadows.json")
unshadowed.write_text(json.dumps(data))
sys.argv = [{str(EXAMPLES / 'numpy_renderer.py')!r}, str(unshadowed), sys.argv[2], "--shading", "phong"]
runpy.run_path(sys.argv[0], run_name="__main__")
"""


def test_missing_shadows_put_the_lights_shadow_mask_first_in_the_viewer(validate_cli, tmp_path):
    script = tmp_path / "no-shadows.py"
    script.write_text(NO_SHADOWS)
    status, result = validate_cli(f"{{python}} {script} {{scene}} {{out}}", "--output-format", "npy",
                                  "--shading", "phong", scenes=("directional_scene",))
    (case,) = result["cases"]
    assert status == 1 and case["problem"].startswith("shadows missing (light 0, directional)")
    page = (tmp_path / "validate" / "index.html").read_text()
    viewer = re.search(r'data-viewer="directional_scene-phong".*?data-control="mask">(.*?)</select>', page,
                       re.S).group(1)
    assert re.findall(r'<option value="([^"]*)"', viewer)[:2] == ["", "shadow_0"]  # after "all pixels"
    assert "The masks the diagnosis is about: shadow_0" in page
