"""`lejon web` in a real browser: the system's headless Chromium, driven by Selenium through the
packaged chromedriver (nothing is downloaded), against the embedded daemon in lockstep.

The page tells the truth: a robot whose services are gone says so and what it last knew;
refusals are sentences with the field; the STOP is an e-stop endpoint one tap away at phone
width (390 x 844), where the map comes first; each path's submitter and the stop state are shown.

Skipped where Chromium is absent; `make test` installs it as root where apt-get exists.
"""

from __future__ import annotations

import asyncio
import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import msgspec
import pytest

from lejon_bus.bridge import Bus
from lejon_bus.client import LejonClient, Refused
from lejon_bus.session import BusOptions
from schemas.figures import Rotate, Translate
from services.daemon import running_services
from services.harness.course import COURSE
from services.web.server import PAGE_ESTOP_TIMEOUT_S, WebServer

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
ROOT = Path(__file__).resolve().parents[2]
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
    assert text == "Refused (figure 1, distance): must not be zero. Nothing changed."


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


@pytest.fixture(scope="module")
def phone() -> Iterator[WebDriver]:
    """A phone's viewport: 390 x 844 CSS pixels."""
    options = webdriver.ChromeOptions()
    options.binary_location = str(CHROMIUM)
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=390,844"):
        options.add_argument(argument)
    driver = webdriver.Chrome(service=Service(executable_path=str(CHROMEDRIVER)), options=options)
    driver.execute_cdp_cmd(
        "Emulation.setDeviceMetricsOverride",
        {"width": 390, "height": 844, "deviceScaleFactor": 3, "mobile": True},
    )
    try:
        yield driver
    finally:
        driver.quit()


def box(element_id: str) -> str:
    rect = f"document.getElementById('{element_id}').getBoundingClientRect()"
    return f"(() => {{ const b = {rect}; return [b.left, b.top, b.width, b.height]; }})()"


@pytest.mark.asyncio
async def test_at_phone_width_the_map_comes_first_and_stop_is_one_tap(
    phone: WebDriver, daemon: BusOptions, web: str
) -> None:
    await open_page(phone, web)
    map_box: Any = await until(phone, box("map-pane"), "the map")
    controls: Any = await until(phone, box("controls"), "the controls")
    stop: Any = await until(phone, box("stop"), "the STOP")
    assert map_box[2] >= 380 and map_box[3] >= 260, "the map fills the width, not a strip"
    assert controls[1] >= map_box[1] + map_box[3] - 1, "the controls below the map"
    assert stop[0] >= 0 and stop[1] >= 0 and stop[0] + stop[2] <= 390 and stop[1] + stop[3] <= 844
    assert stop[2] >= 44 and stop[3] >= 44, "a tap target"
    async with LejonClient("didi", daemon, client="alice") as alice:
        events = alice.estop_events()
        await alice.submit([Translate(20000.0)], "far")
        await until(phone, f"{card_text('didi')}.includes('by alice')", "the submitter")
        await click(phone, "stop")  # one tap
        stopped = await events.get(WAIT_S)
        assert stopped.kind == "stopped" and re.search(r"/page-[a-z0-9]{8}$", stopped.stopped_by[0])
        await until(phone, f"{card_text('didi')}.includes('E-STOP held by')", "the stop state")
        await click(phone, "stop")  # release: still stopped until a resume
        await until(phone, f"{card_text('didi')}.includes('E-STOP released')", "released")
        assert (await alice.state()).stopped
        await click(phone, "resume")  # the page's client may not resume alice's path
        result = "document.getElementById('result').innerText"
        said = await until(phone, f"{result}.startsWith('Refused (client)') && {result}", "whose it is")
        assert said.startswith(
            "Refused (client): the running path far is alice's: resuming it needs the lease"
        )
        await alice.resume()
        moving = f"{card_text('didi')}.includes('MOVING') && !{card_text('didi')}.includes('E-STOP')"
        await until(phone, moving, "moving again")
        await alice.cancel("far")


@pytest.mark.asyncio
async def test_refusals_are_sentences_with_the_field(phone: WebDriver, web: str) -> None:
    await open_page(phone, web)
    result = "document.getElementById('result').innerText"
    await fill(phone, "distance_cm", "abc")
    await click(phone, "submit-figure")
    assert (
        await until(phone, result, "the refusal")
        == 'Refused (distance): "abc" is not a number. Nothing was sent.'
    )
    await fill(phone, "distance_cm", "50")
    await click(phone, "resume")
    text = await until(phone, f"{result}.startsWith('Refused (state)') && {result}", "the state refusal")
    assert text == "Refused (state): cannot resume now: the robot is idle (no figure runs). Nothing changed."
    await fill(phone, "path-json", json.dumps({"figures": [{"type": "translate", "distance_cm": 1}] * 40000}))
    await click(phone, "submit-path")
    text = await until(phone, f"{result}.includes('too large') && {result}", "the size refusal")
    assert (
        text == "The web server refused it: the path is too large (at most 1 MiB of JSON). Nothing changed."
    )


@pytest.mark.asyncio
async def test_a_robot_whose_services_die_says_so_and_what_it_last_knew(
    phone: WebDriver, endpoint: str, tmp_path: Path
) -> None:
    options = BusOptions.for_daemon(listen=(endpoint,))
    client = BusOptions.for_client(connect=(endpoint,))
    server, url = None, ""
    try:
        async with running_services("didi", "didi", mode="lockstep", seed=7, bus=options):
            server = WebServer(await Bus.open(client), None)
            host, port = await server.start("127.0.0.1", 0)
            url = f"http://{host}:{port}"
            await open_page(phone, url)
            await fill(
                phone, "path-json", json.dumps({"figures": [{"type": "translate", "distance_cm": 2e4}]})
            )
            await click(phone, "submit-path")
            await until(phone, f"{card_text('didi')}.includes('MOVING')", "MOVING")
        text = await until(
            phone,
            f"{card_text('didi')}.includes('NO DRIVE-MODEL') && {card_text('didi')}",
            "the services gone",
        )
        assert "services gone (drive-model, rcx-sim, steerer): it may be doing anything" in text
        # what the drive-model last said: the running figure, or (when its answer to the page's
        # last question came before it left) none, its path cancelled as the daemon stopped
        last_known = r"Last known: (MOVING, running cmd-1 #0|(MOVING|IDLE), no figure running)"
        assert re.search(last_known, text), text
        click_result = "document.getElementById('result').innerText"
        await click(phone, "pause")
        said = await until(phone, f"{click_result}.includes('drive-model') && {click_result}", "the refusal")
        assert said == (
            "Refused (robot): the drive-model of didi is gone: nothing can be queued or controlled "
            "till it is back. Nothing changed."
        )
    finally:
        if server is not None:
            await server.close()
            await server.bus.close()


@pytest.mark.asyncio
async def test_a_tab_that_draws_no_frames_still_shows_every_event(phone: WebDriver, web: str) -> None:
    """A background tab gets no animation frames: its cards must still take every update's events
    (before, only the last update's flags before a frame counted, and events went missing)."""
    await open_page(phone, web)
    shown = await run(
        phone.execute_script,
        """
        const realFrame = window.requestAnimationFrame;
        window.requestAnimationFrame = () => 0;   // as a hidden tab: no frames
        apply('didi', {state: 'MOVING', events: [{kind: 'started', command_id: 'bg-1', figure_index: 0,
                       global_pose: [0, 0, 0], reason: '', client: 'alice', at_ms: 0}]});
        apply('didi', {state: 'MOVING', events: []});   // a later update without events
        refreshCards();
        window.requestAnimationFrame = realFrame;
        return document.getElementById('robot-didi').innerText;
        """,
    )
    assert "started bg-1 #0 by alice" in shown


EVENTS = "document.querySelector('#robot-didi .events').innerText"
POSE = "document.querySelector('#robot-didi .pose').innerText"


@pytest.mark.asyncio
async def test_two_tabs_show_the_same_and_a_heading_wrapped(
    browser: WebDriver, phone: WebDriver, daemon: BusOptions, web: str
) -> None:
    """Two pages on one robot: the same events and pose, the heading past a turn as a compass
    reads it with the turn beside it; the legend in the robot's colour; no axis label on another."""
    await open_page(browser, web)
    await open_page(phone, web)
    async with LejonClient("didi", daemon, client="alice") as alice:
        handle = await alice.submit([Translate(20.0), Rotate(400.0)], "h400")
        assert [e.kind for e in await handle.finished(WAIT_S)] == ["finished", "finished"]
        theta = (await alice.state()).pose.theta_deg
    assert 390.0 < theta < 410.0
    # the event and the pose come on their own streams: a loaded host may show the one first
    wrapped = f"θ {theta - 360.0:.1f}° (+1 turn)"  # as a compass reads it, the turn beside
    done = f"{EVENTS}.includes('finished h400 #1 by alice') && {POSE}.includes('{wrapped}')"
    shown = [
        await until(tab, f"{done} && [{EVENTS}, {POSE}]", "the last event and pose")
        for tab in (browser, phone)
    ]
    assert shown[0] == shown[1], "two tabs, the same"
    legend = await run(
        browser.execute_script,
        "return [getComputedStyle(document.querySelector('#legend .truth')).borderTopColor,"
        " getComputedStyle(document.querySelector('#robot-didi .swatch')).backgroundColor]",
    )
    assert legend[0] == legend[1] and legend[0] != "rgb(255, 255, 255)"
    for tab in (browser, phone):
        axis = "window.lejonAxis && window.lejonAxis.length > 3 && window.lejonAxis"
        boxes = await until(tab, axis, "the axis labels")
        assert boxes[0][0] > 300, "the unit at the bottom right"
        for i, a in enumerate(boxes):
            for b in boxes[:i]:
                assert not (a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]), (a, b)


@pytest.mark.asyncio
async def test_a_web_server_gone_is_said_in_words(phone: WebDriver, daemon: BusOptions) -> None:
    server = WebServer(await Bus.open(daemon), None)
    host, port = await server.start("127.0.0.1", 0)
    try:
        await open_page(phone, f"http://{host}:{port}")
    finally:
        await server.close()
        await server.bus.close()
    await click(phone, "pause")
    result = "document.getElementById('result').innerText"
    said = await until(phone, f"{result}.includes('does not answer') && {result}", "the sentence")
    assert said == (
        "The web server does not answer: is `lejon web` still running? Nothing was sent to the robot."
    )
    connection = await until(phone, "document.getElementById('connection').innerText", "the header")
    assert connection.startswith("web server unreachable")


@pytest.mark.asyncio
async def test_after_reset_pose_the_odometric_track_starts_again_at_the_origin(
    browser: WebDriver, daemon: BusOptions, web: str
) -> None:
    """15 cm, then Reset pose (the odometric track breaks, however near), then 10 cm: the odometric
    track goes on from the origin, the true one from where the robot is."""
    await open_page(browser, web)
    async with LejonClient("didi", daemon, client="alice") as alice:
        await (await alice.submit([Translate(15.0)], "before")).finished(WAIT_S)
        await until(browser, f"{card_text('didi')}.includes('finished before #0')", "the first path")
        await click(browser, "reset-pose")
        await until(browser, "robots.get('didi').track.includes(null)", "the break")
        await (await alice.submit([Translate(10.0)], "after")).finished(WAIT_S)
    await until(browser, f"{card_text('didi')}.includes('finished after #0')", "the second path")
    track, truth = await until(
        browser,
        "(() => { const r = robots.get('didi'), t = r.track;"
        " return t[t.length - 1][0] > 9 && [t, r.truthTrack]; })()",
        "the second track",
    )
    cut = track.index(None)
    assert track[cut - 1][0] > 14.0 and track[cut + 1] == [0.0, 0.0], "a break, then the origin"
    assert all(p is not None and p[0] < 14.0 for p in track[cut + 1 :])
    assert None not in truth and truth[-1][0] > 24.0, "the true track goes on past 15 + 10 cm"


def drive_model_process(endpoint: str, state_dir: Path) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", "run", "--services", "drive-model", "--mode", "realtime",
         "--connect", endpoint, "--state-dir", str(state_dir)],
        env={**os.environ, "PYTHONPATH": str(ROOT)}, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip


@pytest.mark.asyncio
async def test_a_drive_model_killed_and_restarted_shows_its_failed_and_an_uncertain_pose(
    phone: WebDriver, endpoint: str, tmp_path: Path
) -> None:
    """The drive-model in a process of its own, SIGKILLed mid-figure and restarted on its journal:
    the page says it is gone, then shows the `failed (drive-model restarted)` it missed and that
    the pose is uncertain."""
    options = BusOptions.for_daemon(listen=(endpoint,))
    robot_side = running_services("didi", "didi", services="steerer,rcx-sim", mode="realtime", bus=options)
    server, first, second = None, drive_model_process(endpoint, tmp_path), None
    try:
        async with robot_side:
            server = WebServer(await Bus.open(BusOptions.for_client(connect=(endpoint,))), None)
            host, port = await server.start("127.0.0.1", 0)
            await open_page(phone, f"http://{host}:{port}")
            far = json.dumps({"figures": [{"type": "translate", "distance_cm": 2e4}], "command_id": "far"})
            await fill(phone, "path-json", far)
            await click(phone, "submit-path")
            await until(phone, f"{card_text('didi')}.includes('started far #0')", "moving")
            first.send_signal(signal.SIGKILL)
            first.wait(WAIT_S)
            await until(phone, f"{card_text('didi')}.includes('NO DRIVE-MODEL')", "the drive-model gone")
            second = drive_model_process(endpoint, tmp_path)
            text = await until(  # the event it missed, and the pose's doubt from the state after it
                phone,
                f"{card_text('didi')}.includes('failed far #0') && {card_text('didi')}.includes('uncertain')"
                f" && {card_text('didi')}",
                "the failed event it missed and the uncertain pose",
            )
            assert "failed far #0 (drive-model restarted)" in text
            assert "uncertain" in text and "(reset-pose once measured)" in text
            assert "NO DRIVE-MODEL" not in text
    finally:
        for process in (first, second):
            if process is not None and process.poll() is None:
                process.kill()
                process.wait(WAIT_S)
        if server is not None:
            await server.close()
            await server.bus.close()


@pytest.mark.asyncio
async def test_the_card_shows_who_holds_the_lease_and_the_page_is_refused_by_name(
    browser: WebDriver, daemon: BusOptions, web: str
) -> None:
    await open_page(browser, web)
    async with LejonClient("didi", daemon, client="alice") as alice, alice.lease(ttl_s=30.0) as lease:
        until_utc = lease.until[11:19]
        shown = await until(
            browser, f"{card_text('didi')}.includes('leased by alice') && {card_text('didi')}", "the holder"
        )
        assert f"leased by alice until {until_utc} UTC" in shown
        await fill(browser, "distance_cm", "10")
        await click(browser, "submit-figure")
        result = "document.getElementById('result').innerText"
        said = await until(browser, f"{result}.startsWith('Refused (lease)') && {result}", "the refusal")
        assert said.startswith(f"Refused (lease): robot leased by alice until {lease.until} (")
        assert said.endswith(". Nothing changed.")
    await until(browser, f"!{card_text('didi')}.includes('leased by')", "the lease returned")


async def open_tab(driver: WebDriver, url: str, guard: bool) -> str:
    """A new tab on the page, guarding or not; returns the tab's e-stop station."""
    await run(driver.switch_to.new_window, "tab")
    await open_page(driver, url)
    await until(driver, "!document.getElementById('guard').disabled", "the guard offered")
    if guard:
        await click(driver, "guard")
        await until(driver, "guarding && lastCheckIn > 0", "the first check-in")
    station: str = await run(driver.execute_script, "return station")
    return station


@pytest.mark.asyncio
async def test_a_guarding_tab_closed_mid_figure_stops_the_robot_until_released(
    browser: WebDriver, realtime: BusOptions, realtime_web: str
) -> None:
    """Guard on, the tab closed while a figure runs: its endpoint falls silent, the steerer and the
    RCX stop, the figure pauses, a resume is refused; a release from another page lets it go on."""
    first = browser.current_window_handle
    async with LejonClient("didi", realtime, client="alice") as alice:
        events = alice.estop_events()
        station = await open_tab(browser, realtime_web, guard=True)
        far = await alice.submit([Translate(20000.0)], "far")
        await until(browser, f"{card_text('didi')}.includes('MOVING')", "MOVING")
        last_check_in_ms = await run(browser.execute_script, "return lastCheckIn")
        await run(browser.close)
        closed = time.time()
        await run(browser.switch_to.window, first)
        stopped = await events.get(PAGE_ESTOP_TIMEOUT_S + WAIT_S)
        now = time.time()
        print(
            f"\ntab closed -> {stopped.service} stopped {now - closed:.3f} s; its last check-in -> "
            f"stopped {now - last_check_in_ms / 1000:.3f} s (timeout {PAGE_ESTOP_TIMEOUT_S} s)"
        )
        assert stopped.kind == "stopped" and stopped.stopped_by[0].endswith(f"/{station}")
        assert "did not check in within its timeout" in stopped.reason
        await open_page(browser, realtime_web)  # another page
        await until(browser, f"{card_text('didi')}.includes('paused far #0')", "the figure paused")
        assert [e.kind for e in far.events if e.kind == "paused"] == ["paused"]
        with pytest.raises(Refused) as refused:
            await alice.resume()
        assert refused.value.field == "estop" and station in refused.value.rule
        await click(browser, "stop")  # press and release: that of the tab gone is released too
        await click(browser, "stop")
        await until(browser, f"{card_text('didi')}.includes('E-STOP released')", "released")
        assert (await alice.resume()).state == "MOVING"
        await alice.cancel("far")


@pytest.mark.asyncio
async def test_a_tab_that_does_not_guard_stops_nothing_when_closed(
    browser: WebDriver, realtime: BusOptions, realtime_web: str
) -> None:
    first = browser.current_window_handle
    async with LejonClient("didi", realtime, client="alice") as alice:
        events = alice.estop_events()
        await open_tab(browser, realtime_web, guard=False)
        await alice.submit([Translate(20000.0)], "far")
        await until(browser, f"{card_text('didi')}.includes('MOVING')", "MOVING")
        await run(browser.close)
        await run(browser.switch_to.window, first)
        with pytest.raises(TimeoutError):  # nothing to await: no stop within the timeout and more
            await events.get(PAGE_ESTOP_TIMEOUT_S + 1.0)
        state = await alice.state()
        assert state.state == "MOVING" and not state.stopped
        await alice.cancel("far")
