"""The report in a real headless Chromium: it loads cleanly, every image decodes, every link resolves."""

from __future__ import annotations

from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np
import pytest
from environment_support import require_browser
from PIL import Image
from synthetic_report import WIDTH, build_report

from harness.report import write_report
from harness.report._render import PIXEL_ART_MAX_WIDTH
from harness.report.screenshot import headless_chromium, screenshot


@pytest.fixture(autouse=True, scope="module")
def _browser():
    require_browser()


# A page of text on white has a few hundred colours (anti-aliased glyphs); the shaded images add thousands.
# Fewer than this means the screenshot shows nothing but blank page or one flat colour.
MIN_SCREENSHOT_COLOURS = 64


@pytest.fixture(scope="module")
def loaded(tmp_path_factory):
    """The synthetic report, opened in one browser for all tests of this module: (driver, report folder)."""
    out_dir = tmp_path_factory.mktemp("report")
    index = write_report(out_dir, build_report(out_dir))
    with headless_chromium(tmp_path_factory.mktemp("profile")) as driver:
        driver.get(index.as_uri())
        yield driver, out_dir


def severe_messages(driver) -> list[str]:
    return [entry["message"] for entry in driver.get_log("browser") if entry["level"] == "SEVERE"]


def test_page_loads_without_console_errors(loaded):
    driver, _ = loaded
    assert severe_messages(driver) == []


def test_every_image_resolves_and_decodes(loaded):
    driver, _ = loaded
    images = driver.execute_script(
        "return Array.from(document.images, i => [i.getAttribute('src'), i.complete, i.naturalWidth, i.alt])"
    )
    # 2 scenes x (reference + 3 renders + 3 heat maps) + 2 figures.
    assert len(images) == 16
    for source, complete, natural_width, alt in images:
        assert complete and natural_width > 0, source
        assert alt.strip(), source


def test_pixel_art_is_enlarged_and_pixelated(loaded):
    driver, _ = loaded
    tiles = driver.execute_script(
        "return Array.from(document.querySelectorAll('.tile img'), i => "
        "[i.naturalWidth, i.clientWidth, getComputedStyle(i).imageRendering])"
    )
    assert tiles
    for natural_width, shown_width, rendering in tiles:
        assert natural_width == WIDTH <= PIXEL_ART_MAX_WIDTH
        assert shown_width >= 2 * natural_width
        assert rendering == "pixelated"


def test_relative_links_name_existing_files_and_anchors_exist(loaded):
    driver, out_dir = loaded
    links = driver.execute_script("return Array.from(document.links, a => a.getAttribute('href'))")
    ids = set(driver.execute_script("return Array.from(document.querySelectorAll('[id]'), e => e.id)"))
    files = [link for link in links if not link.startswith("#")]
    anchors = [link[1:] for link in links if link.startswith("#")]
    assert files and anchors
    for link in files:
        parts = urlsplit(link)
        assert not parts.scheme and not parts.netloc, f"{link} leaves the report folder"
        assert (out_dir / unquote(parts.path)).is_file(), link
    assert set(anchors) <= ids


def test_contents_link_every_section_in_page_order(loaded):
    driver, _ = loaded
    toc = driver.execute_script(
        "return Array.from(document.querySelectorAll('nav#contents a'), "
        "a => [a.hash.slice(1), a.textContent])"
    )
    sections = driver.execute_script(
        "return Array.from(document.querySelectorAll('main section[id]'), s => "
        "[s.id, s.querySelector('h2, h3').textContent])"
    )
    assert toc == sections
    assert [identifier for identifier, _ in toc] == [
        "summary",
        "scenes",
        "scene-disc-a",
        "scene-disc-b",
        "mach-bands",
        "speed",
        "metrics",
        "reference-set",
        "environment",
    ]


def test_screenshot_shows_the_rendered_page(loaded, tmp_path):
    driver, _ = loaded
    driver.execute_script("document.getElementById('scene-disc-a').scrollIntoView()")
    path = tmp_path / "report.png"
    assert driver.save_screenshot(str(path))
    pixels = np.asarray(Image.open(path).convert("RGB")).reshape(-1, 3)
    assert len(np.unique(pixels, axis=0)) >= MIN_SCREENSHOT_COLOURS


def test_console_check_catches_a_missing_image(tmp_path):
    """Control for the tests above: a report whose image vanished after writing shows the failure."""
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    index = write_report(out_dir, build_report(out_dir))
    (out_dir / "Disc_A" / "flat.png").unlink()
    with headless_chromium(tmp_path / "profile") as driver:
        driver.get(index.as_uri())
        broken = driver.execute_script(
            "return Array.from(document.images).filter(i => i.naturalWidth === 0)"
            ".map(i => i.getAttribute('src'))"
        )
        assert broken == ["Disc_A/flat.png"]
        assert any("flat.png" in message for message in severe_messages(driver))


def test_screenshot_writes_the_first_screen_at_the_requested_size(tmp_path):
    out_dir = tmp_path / "report"
    out_dir.mkdir()
    index = write_report(out_dir, build_report(out_dir))
    path = screenshot(index, tmp_path / "first.png", width=800, height=600)
    with Image.open(path) as image:
        assert image.size == (800, 600)
        pixels = np.asarray(image.convert("RGB")).reshape(-1, 3)
    assert len(np.unique(pixels, axis=0)) >= MIN_SCREENSHOT_COLOURS


def test_screenshot_of_a_missing_page_is_rejected(tmp_path):
    with pytest.raises(ValueError, match="index_html"):
        screenshot(Path(tmp_path / "absent.html"), tmp_path / "shot.png")
