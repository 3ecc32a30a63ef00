"""The viewer in a real headless Chromium, from file://: it loads its data when shown and without error, flips,
splits, zooms, exposes and reads out the values that were written."""

from __future__ import annotations

from urllib.parse import unquote, urlsplit

import numpy as np
import pytest
from environment_support import require_browser
from selenium.webdriver.common.action_chains import ActionChains
from selenium.webdriver.support.ui import WebDriverWait
from synthetic_report import build_report, shaded_disc, viewer_aovs

from harness.report import write_report
from harness.report.screenshot import headless_chromium


@pytest.fixture(autouse=True, scope="module")
def _browser():
    require_browser()


#: A pixel inside the disc whose linear values are below 1/2, so that one stop more stays unclipped.
PIXEL = (42, 32)
#: Generous: loading is a few ms; the wait only bounds a hang, the tests time nothing.
LOAD_WAIT_S = 30
#: The readout shows 5 significant digits of a float16 value.
READOUT_RTOL = 5e-5


def viewer(key: str) -> str:
    return f"window.harnessViewers[{key!r}]"


def state_of(driver, key: str) -> str:
    return driver.execute_script(f"return {viewer(key)}.root.dataset.state")


def show(driver, key: str) -> None:
    """Scroll the viewer into view and wait until its data are loaded."""
    driver.execute_script(f"{viewer(key)}.root.scrollIntoView()")
    WebDriverWait(driver, LOAD_WAIT_S).until(lambda d: state_of(d, key) != "loading" and state_of(d, key) != "pending")
    assert state_of(driver, key) == "ready"


def set_control(driver, key: str, control: str, value) -> None:
    driver.execute_script(
        f"const c = {viewer(key)}.controls[arguments[0]]; c.value = arguments[1];"
        "c.dispatchEvent(new Event(c.tagName === 'SELECT' ? 'change' : 'input'))",
        control, str(value))


def canvas_pixels(driver, key: str) -> str:
    return driver.execute_script(f"return {viewer(key)}.canvas.toDataURL()")


def shown(driver, key: str, pixel=PIXEL) -> list[int]:
    return driver.execute_script(f"return {viewer(key)}.shown(arguments[0], arguments[1])", *pixel)


def point_at(driver, key: str, pixel=PIXEL) -> dict[str, str]:
    """Move the mouse over a pixel's centre; the readout's rows (row id -> text)."""
    driver.execute_script(
        f"const v = {viewer(key)}, p = v.clientPoint(arguments[0], arguments[1]);"
        "v.canvas.dispatchEvent(new MouseEvent('mousemove', {clientX: p.clientX, clientY: p.clientY, bubbles: true}))",
        *pixel)
    return dict(driver.execute_script(
        f"return Array.from({viewer(key)}.readout.querySelectorAll('tr'), "
        "r => [r.dataset.row, r.cells[1].textContent])"))


def severe_messages(driver) -> list[str]:
    return [entry["message"] for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]


@pytest.fixture(scope="module")
def opened(tmp_path_factory):
    """The synthetic report with viewers, opened from file:// in one browser: (driver, folder, model)."""
    out_dir = tmp_path_factory.mktemp("report")
    model = build_report(out_dir, viewers=True)
    index = write_report(out_dir, model)
    with headless_chromium(tmp_path_factory.mktemp("profile")) as driver:
        driver.get(index.as_uri())
        yield driver, out_dir, model


@pytest.fixture
def page(opened):
    """The page with the first viewer shown and every control back at its default."""
    driver, out_dir, model = opened
    driver.refresh()
    show(driver, "Disc_A")
    return driver


def test_viewers_load_only_when_shown(opened):
    driver, _, _ = opened
    driver.refresh()
    driver.execute_script("window.scrollTo(0, 0)")
    scripts = driver.execute_script("return Array.from(document.scripts, s => s.getAttribute('src'))")
    assert state_of(driver, "Disc_B") == "pending"
    assert "viewer-data/Disc_B.js" not in scripts
    show(driver, "Disc_B")
    scripts = driver.execute_script("return Array.from(document.scripts, s => s.getAttribute('src'))")
    assert "viewer-data/Disc_B.js" in scripts


def test_every_viewer_loads_without_console_errors(opened):
    driver, _, model = opened
    driver.refresh()
    for scene in model["scenes"]:
        show(driver, scene["viewer"]["key"])
    assert severe_messages(driver) == []


def test_every_resource_of_the_page_is_a_file_of_its_folder(opened):
    driver, out_dir, model = opened
    driver.refresh()
    for scene in model["scenes"]:
        show(driver, scene["viewer"]["key"])
    sources = driver.execute_script(
        "return Array.from(document.querySelectorAll('[src], link[href]'), e => e.getAttribute('src') || e.href)")
    assert "viewer-data/Disc_A.js" in sources and "viewer-data/Disc_B.js" in sources
    for source in sources:
        parts = urlsplit(source)
        assert not parts.scheme and not parts.netloc and (out_dir / unquote(parts.path)).is_file(), source


def test_the_policy_blocks_any_network_request(tmp_path):
    """The page works from file:// with no network: a request to a server (here a fetch the viewer never
    makes) is refused by the page's own policy before it leaves the browser."""
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    index = write_report(out_dir, build_report(out_dir, viewers=True))
    with headless_chromium(tmp_path / "profile") as driver:
        driver.get(index.as_uri())
        show(driver, "Disc_A")
        blocked = driver.execute_async_script(
            "const done = arguments[arguments.length - 1];"
            "document.addEventListener('securitypolicyviolation', e => done(e.effectiveDirective));"
            "fetch('http://127.0.0.1:9/').catch(() => {});")
        assert blocked == "connect-src"


def test_every_link_and_data_file_resolves(opened):
    driver, out_dir, _ = opened
    links = driver.execute_script("return Array.from(document.links, a => a.getAttribute('href'))")
    ids = set(driver.execute_script("return Array.from(document.querySelectorAll('[id]'), e => e.id)"))
    sources = driver.execute_script(
        "return Array.from(document.querySelectorAll('[data-src]'), e => e.getAttribute('data-src'))")
    assert len(sources) == 2
    for link in links + sources:
        if link.startswith("#"):
            assert link[1:] in ids, link
        else:
            assert (out_dir / unquote(link)).is_file(), link


def test_flipping_swaps_a_and_b_on_the_canvas(page):
    before = canvas_pixels(page, "Disc_A")
    a_pixel = shown(page, "Disc_A")
    page.execute_script(f"{viewer('Disc_A')}.controls.flip.click()")
    assert canvas_pixels(page, "Disc_A") != before
    assert shown(page, "Disc_A") != a_pixel
    # The key F flips back.
    page.execute_script(
        f"{viewer('Disc_A')}.canvas.dispatchEvent(new KeyboardEvent('keydown', {{key: 'f', bubbles: true}}))")
    assert canvas_pixels(page, "Disc_A") == before


def test_split_shows_a_left_of_the_slider_and_b_right_of_it(page):
    a_pixel = shown(page, "Disc_A")
    set_control(page, "Disc_A", "mode", "b")
    b_pixel = shown(page, "Disc_A")
    assert a_pixel != b_pixel
    set_control(page, "Disc_A", "mode", "split")
    for split, expected in ((0, b_pixel), (1, a_pixel)):
        set_control(page, "Disc_A", "split", split)
        assert shown(page, "Disc_A") == expected


def test_one_stop_more_doubles_a_linear_value_in_linear_display(page):
    x, y = PIXEL
    value = shaded_disc()[y, x].astype(np.float16).astype(np.float64)
    assert value.max() < 0.5
    set_control(page, "Disc_A", "display", "linear")
    at_zero = np.array(shown(page, "Disc_A")[:3])
    assert np.array_equal(at_zero, np.round(255 * value))
    set_control(page, "Disc_A", "stops", 1)
    at_one = np.array(shown(page, "Disc_A")[:3])
    # Each shown value is rounded to 8 bits once: 2 * round(255 v) and round(510 v) differ by at most 1.
    assert np.all(np.abs(at_one - 2 * at_zero) <= 1)
    assert np.array_equal(at_one, np.round(510 * value))


def test_readout_shows_the_written_values_of_a_pixel(page, opened):
    _, _, model = opened
    x, y = PIXEL
    reference = shaded_disc()
    rows = point_at(page, "Disc_A")
    assert rows["pixel"] == f"{x}, {y}"

    def numbers(text: str) -> np.ndarray:
        return np.array([float(v) for v in text.split()])

    expected = {"reference": reference, "flat": shaded_disc(levels=4), "phong": shaded_disc(levels=64)}
    for label, image in expected.items():
        np.testing.assert_allclose(numbers(rows[f"layer:{label}"]), image[y, x].astype(np.float16), rtol=READOUT_RTOL)
    covered = reference.sum(axis=-1) > 0
    aovs = viewer_aovs(reference, covered)
    np.testing.assert_allclose(numbers(rows["aov:depth"]), [np.float16(aovs["depth"][y, x])], rtol=READOUT_RTOL)
    np.testing.assert_allclose(numbers(rows["aov:diffuse"]), reference[y, x].astype(np.float16), rtol=READOUT_RTOL)
    assert rows["masks"] == "all, covered"
    assert rows["layer:reference"] and model["scenes"][0]["viewer"]["masks"] == ["all", "covered", "empty"]


def test_zoom_keeps_pixels_square_and_the_readout_on_the_pixel(page):
    before = shown(page, "Disc_A")
    scale = page.execute_script(f"return {viewer('Disc_A')}.scale")
    page.execute_script(f"{viewer('Disc_A')}.controls['zoom-in'].click()")
    assert page.execute_script(f"return {viewer('Disc_A')}.scale") == 2 * scale
    # Nearest neighbour: the pixel's centre shows exactly its colour, at every zoom; its readout is its own.
    assert shown(page, "Disc_A") == before
    assert point_at(page, "Disc_A")["pixel"] == f"{PIXEL[0]}, {PIXEL[1]}"


def test_dragging_pans_and_a_click_flips(page):
    canvas = page.execute_script(f"return {viewer('Disc_A')}.canvas")
    before = page.execute_script(f"return {viewer('Disc_A')}.clientPoint(arguments[0], arguments[1])", *PIXEL)
    colour = shown(page, "Disc_A")
    ActionChains(page).move_to_element(canvas).click_and_hold().move_by_offset(40, 10).release().perform()
    after = page.execute_script(f"return {viewer('Disc_A')}.clientPoint(arguments[0], arguments[1])", *PIXEL)
    assert (after["clientX"] - before["clientX"], after["clientY"] - before["clientY"]) == pytest.approx((40, 10))
    assert shown(page, "Disc_A") == colour
    assert point_at(page, "Disc_A")["pixel"] == f"{PIXEL[0]}, {PIXEL[1]}"
    ActionChains(page).move_to_element(canvas).click().perform()
    assert page.execute_script(f"return {viewer('Disc_A')}.controls.mode.value") == "b"


def test_error_view_shows_its_scale_with_the_largest_error(page):
    set_control(page, "Disc_A", "view", "abs")
    reference, flat = shaded_disc().astype(np.float16), shaded_disc(levels=4).astype(np.float16)
    largest = np.abs(flat.astype(np.float64) - reference).mean(axis=-1).max()
    ticks = page.execute_script(
        f"return Array.from({viewer('Disc_A')}.scaleNote.querySelectorAll('.ticks span'), s => Number(s.textContent))")
    assert ticks[0] == 0
    np.testing.assert_allclose(ticks[2], largest, rtol=READOUT_RTOL)
    # In the empty mask nothing is left to measure: every pixel dims, the canvas changes.
    before = canvas_pixels(page, "Disc_A")
    set_control(page, "Disc_A", "mask", "empty")
    assert canvas_pixels(page, "Disc_A") != before
    set_control(page, "Disc_A", "b", "phong")
    set_control(page, "Disc_A", "view", "map:flip")
    assert "flip of phong" in page.execute_script(f"return {viewer('Disc_A')}.scaleNote.textContent")


def test_a_missing_data_file_shows_as_a_failed_viewer_and_a_console_error(tmp_path):
    """Control for the load checks above: the failure they look for does show."""
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    index = write_report(out_dir, build_report(out_dir, viewers=True))
    (out_dir / "viewer-data" / "Disc_A.js").unlink()
    with headless_chromium(tmp_path / "profile") as driver:
        driver.get(index.as_uri())
        driver.execute_script(f"{viewer('Disc_A')}.root.scrollIntoView()")
        WebDriverWait(driver, LOAD_WAIT_S).until(lambda d: state_of(d, "Disc_A") == "failed")
        assert any("Disc_A.js" in message for message in severe_messages(driver))


def test_a_screenshot_at_a_viewer_waits_until_it_has_loaded(tmp_path):
    from PIL import Image

    from harness.report.screenshot import screenshot

    out_dir = tmp_path / "report"
    out_dir.mkdir()
    index = write_report(out_dir, build_report(out_dir, viewers=True))
    png = screenshot(index, tmp_path / "viewer.png", 900, 700, at='[data-viewer="Disc_B"]')
    pixels = np.asarray(Image.open(png).convert("RGB")).reshape(-1, 3)
    assert len(np.unique(pixels, axis=0)) > 256  # the shaded disc on the canvas, not only text and frames
    # It waits for the viewer's data: a viewer that cannot load them is an error, not a screenshot of a blank.
    (out_dir / "viewer-data" / "Disc_B.js").unlink()
    with pytest.raises(RuntimeError, match="did not load"):
        screenshot(index, tmp_path / "failed.png", at='[data-viewer="Disc_B"]')
    with pytest.raises(ValueError, match="no element of the page matches"):
        screenshot(index, tmp_path / "none.png", at="#no-such-section")
