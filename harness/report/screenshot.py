"""Headless Chromium (Debian's ``chromium`` + ``chromium-driver``, driven by Selenium): report screenshots.

``python -m harness.report.screenshot out/demo/index.html docs/img/report.png`` writes the report's first screen,
as shown in the README; a CSS selector after it (e.g. ``'#scene-teapot .viewer'``) the screen from that element
on, a viewer there loaded and pointed at. The browser tests in ``tests/report`` use :func:`headless_chromium` too.
"""

from __future__ import annotations

import contextlib
import shutil
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

#: Where Debian installs the browser and its driver (``apt-get install chromium chromium-driver``).
CHROMIUM = "/usr/bin/chromium"
CHROMEDRIVER = "/usr/bin/chromedriver"
#: No sandbox (containers run as root), no GPU, no /dev/shm (small in containers: tabs crash when it fills),
#: and nothing that talks to the network on its own: the page is the only thing the browser loads, so any
#: console message comes from the report.
CHROMIUM_FLAGS = (
    "--headless",
    "--no-sandbox",
    "--disable-dev-shm-usage",
    "--disable-gpu",
    "--disable-background-networking",
    "--no-first-run",
    "--disable-component-update",
    "--disable-sync",
    "--disable-quic",
)


def chromium_missing() -> str | None:
    """Why :func:`headless_chromium` cannot start (the fix included), or ``None`` when it can."""
    try:
        import selenium  # noqa: F401
    except ImportError:
        return "selenium is not installed: pip install selenium"
    for program in (CHROMIUM, CHROMEDRIVER):
        if shutil.which(program) is None:
            return f"{program} is not installed: apt-get install chromium chromium-driver"
    return None


@contextlib.contextmanager
def headless_chromium(user_data_dir: str | Path, *, width: int = 1280, height: int = 900) -> Iterator:
    """A Selenium Chrome driver for a fresh headless Chromium whose browser console log can be read.

    Parameters
    ----------
    user_data_dir
        An empty directory for the browser profile (a fresh one per browser, so no state carries over).
    width, height
        The viewport size in CSS pixels (one device pixel each), which is also the size of a screenshot.

    Yields
    ------
    selenium.webdriver.Chrome
        The driver; ``driver.get_log("browser")`` returns every console message (level ``SEVERE`` for errors).

    Raises
    ------
    ValueError
        If ``width`` or ``height`` is not positive.
    RuntimeError
        If Chromium, chromedriver or Selenium is missing (the message says what to install).
    """
    if width <= 0 or height <= 0:
        raise ValueError(f"width and height must be positive, got {width}x{height}")
    missing = chromium_missing()
    if missing:
        raise RuntimeError(missing)
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = CHROMIUM
    for flag in (*CHROMIUM_FLAGS, f"--user-data-dir={user_data_dir}", f"--window-size={width},{height}"):
        options.add_argument(flag)
    options.set_capability("goog:loggingPrefs", {"browser": "ALL"})
    driver = webdriver.Chrome(service=Service(CHROMEDRIVER), options=options)
    try:
        # The window size includes the (invisible) browser frame; this sets the page's viewport exactly.
        driver.execute_cdp_cmd(
            "Emulation.setDeviceMetricsOverride",
            {"width": width, "height": height, "deviceScaleFactor": 1, "mobile": False},
        )
        yield driver
    finally:
        driver.quit()


def screenshot(index_html: str | Path, out_png: str | Path, width: int = 1280, height: int = 900, *,
               at: str | None = None, timeout: float = 30.0) -> Path:
    """Save a PNG of an HTML file's first screen (``width`` × ``height``) as headless Chromium shows it, or of
    the screen that starts at the first element matching the CSS selector ``at``.

    A viewer there (:mod:`harness.report.viewer`, loaded when it comes into view) is waited for until it is
    ready, and the pointer rests on its canvas's centre, so that its readout shows that pixel's values.

    Parameters
    ----------
    index_html
        The page, e.g. a report's ``index.html``.
    out_png
        The PNG to write (replaced if it exists).
    width, height
        The browser window, in CSS pixels.
    at
        A CSS selector, e.g. ``.viewer``; None: the top of the page.
    timeout
        Seconds to wait for a viewer at ``at`` to load.

    Returns
    -------
    Path
        ``out_png``.

    Raises
    ------
    ValueError
        If ``index_html`` does not exist, the size is not positive or nothing on the page matches ``at``.
    RuntimeError
        If the browser is not installed, a viewer at ``at`` does not load or the screenshot fails.
    """
    page = Path(index_html).resolve()
    if not page.is_file():
        raise ValueError(f"index_html: {page} does not exist; write the report first")
    out_png = Path(out_png)
    with tempfile.TemporaryDirectory(prefix="chromium-profile-") as profile:
        with headless_chromium(profile, width=width, height=height) as driver:
            # get() returns after the load event, i.e. once every (non-lazy) image has loaded.
            driver.get(page.as_uri())
            if at is not None:
                _show(driver, at, timeout)
            if not driver.save_screenshot(str(out_png)):
                raise RuntimeError(f"Chromium could not write the screenshot {out_png}")
    return out_png


def _show(driver, at: str, timeout: float) -> None:
    """Scroll the first element matching ``at`` to the top; a viewer there is waited for and pointed at."""
    from selenium.webdriver.common.action_chains import ActionChains
    from selenium.webdriver.common.by import By
    from selenium.webdriver.support.ui import WebDriverWait

    found = driver.find_elements(By.CSS_SELECTOR, at)
    if not found:
        raise ValueError(f"at: no element of the page matches {at!r}")
    element = found[0]
    driver.execute_script("arguments[0].scrollIntoView({block: 'start'});", element)
    viewer = element if element.get_attribute("data-viewer") else next(
        iter(element.find_elements(By.CSS_SELECTOR, "[data-viewer]")), None)
    if viewer is None:
        return
    WebDriverWait(driver, timeout).until(lambda d: viewer.get_attribute("data-state") in ("ready", "failed"))
    if viewer.get_attribute("data-state") != "ready":
        raise RuntimeError(f"the viewer at {at!r} did not load (see the browser console)")
    ActionChains(driver).move_to_element(viewer.find_element(By.CSS_SELECTOR, "canvas")).perform()


if __name__ == "__main__":
    if len(sys.argv) not in (3, 4):
        sys.exit("usage: python -m harness.report.screenshot INDEX_HTML OUT_PNG [CSS_SELECTOR]")
    print(screenshot(sys.argv[1], sys.argv[2], at=sys.argv[3] if len(sys.argv) == 4 else None))
