"""`lejon web` in a real browser: the system's headless Chromium, driven by Selenium through the
packaged chromedriver (nothing is downloaded), against the embedded daemon in lockstep.

Skipped where Chromium is absent; `make test` installs it as root where apt-get exists.
"""

from __future__ import annotations

import asyncio
import json
import os
import shutil
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest

from services.harness.course import COURSE

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
CHROMEDRIVER = shutil.which("chromedriver")
if CHROMIUM is None or CHROMEDRIVER is None:
    pytest.skip(
        "browser tests need Chromium and its driver: apt-get install chromium chromium-driver "
        "(`make test` does it as root where apt-get exists)",
        allow_module_level=True,
    )

from selenium import webdriver  # noqa: E402 (only where Chromium is)
from selenium.webdriver.chrome.service import Service  # noqa: E402
from selenium.webdriver.remote.webdriver import WebDriver  # noqa: E402
from selenium.webdriver.support.ui import WebDriverWait  # noqa: E402

WAIT_S = 20.0
SCREENSHOT_ENV = "LEJON_WEB_SCREENSHOT"
"""Also write the course's screenshot there (docs/img/web.png is made so)."""


@pytest.fixture(scope="module")
def browser() -> Iterator[WebDriver]:
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,860"):
        options.add_argument(argument)
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
    try:
        yield driver
    finally:
        driver.quit()


async def run(call: Callable[..., Any], *args: Any) -> Any:
    """A blocking Selenium call off the loop, so that the daemon and the server go on."""
    return await asyncio.to_thread(call, *args)


async def until(driver: WebDriver, script: str, what: str) -> Any:
    """Wait (bounded) until the page's JavaScript expression `script` is truthy; return its value."""
    wait = WebDriverWait(driver, WAIT_S, poll_frequency=0.05)
    return await run(wait.until, lambda d: d.execute_script(f"return {script}"), f"waited for {what}")


def card_text(robot: str) -> str:
    return f"(document.getElementById('robot-{robot}') || {{innerText: ''}}).innerText"


async def open_page(driver: WebDriver, url: str) -> None:
    await run(driver.get, url)
    await until(driver, "document.querySelectorAll('#robot-didi .presence .up').length === 3", "presence")


async def click(driver: WebDriver, element_id: str) -> None:
    await run(lambda: driver.find_element("id", element_id).click())


async def fill(driver: WebDriver, element_id: str, text: str) -> None:
    await run(driver.execute_script, f"document.getElementById('{element_id}').value = arguments[0]", text)


@pytest.mark.asyncio
async def test_that_the_page_drives_the_demo_course_and_shows_it(
    browser: WebDriver, web: str, tmp_path: Path
) -> None:
    await open_page(browser, web)
    path = {"figures": msgspec.to_builtins(list(COURSE)), "command_id": "demo-course"}
    await fill(browser, "path-json", json.dumps(path))
    await click(browser, "submit-path")
    result = await until(browser, "document.getElementById('result').innerText", "the reply")
    assert result == "accepted demo-course: 8 figure(s), queue position 0"
    await until(browser, f"{card_text('didi')}.includes('finished demo-course #7')", "the last finished")
    await until(browser, f"{card_text('didi')}.includes('IDLE')", "IDLE")
    drawn = await run(browser.execute_script, "return window.lejonDrawn.length")
    assert drawn > 0, "the map was drawn from reports"
    didi = await run(
        browser.execute_script,
        "const r = robots.get('didi'); return [r.track.length, r.truthTrack.length, r.commanded.ends.length]",
    )
    assert didi[0] > 100 and didi[1] > 100, "odometric and true tracks of a 420 cm course"
    assert didi[2] == 9, "the commanded course: its start and the end of each of its 8 figures"
    shot = tmp_path / "web.png"
    assert await run(browser.save_screenshot, str(shot))
    assert shot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and shot.stat().st_size > 20_000
    if os.environ.get(SCREENSHOT_ENV):
        shutil.copy(shot, os.environ[SCREENSHOT_ENV])


@pytest.mark.asyncio
async def test_that_a_refused_figure_shows_its_field(browser: WebDriver, web: str) -> None:
    await open_page(browser, web)
    await fill(browser, "distance_cm", "0")
    await click(browser, "submit-figure")
    await until(browser, "document.getElementById('result').className === 'refused'", "the refusal")
    text = await run(browser.execute_script, "return document.getElementById('result').innerText")
    assert text == "refused figures[0].distance_cm: must not be zero"


@pytest.mark.asyncio
async def test_that_pause_and_cancel_from_the_page_act_on_the_robot(browser: WebDriver, web: str) -> None:
    await open_page(browser, web)
    await fill(browser, "path-json", json.dumps({"figures": [{"type": "translate", "distance_cm": 2e4}]}))
    await click(browser, "submit-path")
    await until(browser, f"{card_text('didi')}.includes('MOVING')", "MOVING")
    await click(browser, "pause")
    await until(browser, f"{card_text('didi')}.includes('PAUSED')", "PAUSED")
    await until(browser, f"{card_text('didi')}.includes('paused cmd-1 #0')", "the paused event")
    await click(browser, "cancel")
    await until(browser, f"{card_text('didi')}.includes('cancelled cmd-1 #0')", "the cancelled event")
    result = await run(browser.execute_script, "return document.getElementById('result').innerText")
    assert result == "cancel done, state IDLE: cmd-1"
