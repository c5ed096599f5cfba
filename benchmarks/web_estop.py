"""The page's STOP: a tap in headless Chromium → the RCX braked (prints figures, asserts nothing).

Realtime DIDI (100 ms time base), `lejon run` in a process of its own, `lejon web` (its server) in
this process, the page in headless Chromium. Each tap is stamped by the page (the wall clock, as
`performance.timeOrigin + performance.now()` just before the click) and timed to the RCX's
`estop/event/rcx` `stopped` and the steerer's braking `MotorCommand` as this process receives
them (the same wall clock): a tap → the page's WebSocket → the server's check-in on
`estop/endpoint/<client>` → the steerer and the RCX. Between taps the page releases (a second tap)
and the client that drives resumes. Needs chromium and chromedriver.

    .venv/bin/python benchmarks/web_estop.py [--presses 30]
"""

from __future__ import annotations

import argparse
import asyncio
import shutil
import subprocess
import sys
import time
from pathlib import Path

from processes import percentiles

from lejon_bus.bridge import Bus, Subscription
from lejon_bus.client import LejonClient
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.estop import EStopEvent
from schemas.figures import Translate
from schemas.rcx import MotorCommand
from services.web.server import WebServer

ROOT = Path(__file__).resolve().parents[1]
TIMEOUT_S = 10.0


async def event(events: Subscription[EStopEvent], kind: str, service: str) -> float:
    async with asyncio.timeout(TIMEOUT_S):
        while True:
            e = await events.get(TIMEOUT_S)
            if e.kind == kind and e.service == service:
                return time.time() * 1000.0


async def brake(motors: Subscription[MotorCommand]) -> float:
    async with asyncio.timeout(TIMEOUT_S):
        while True:
            command = await motors.get(TIMEOUT_S)
            if all(m.mode == "stop" for m in command.motors):
                return time.time() * 1000.0


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presses", type=int, default=30)
    args = parser.parse_args()
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service
    from selenium.webdriver.support.ui import WebDriverWait

    endpoint, keys = free_endpoint(), Keys("didi")
    daemon = subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", "run", "--mode", "realtime", "--listen", endpoint],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    options = webdriver.ChromeOptions()
    options.binary_location = str(shutil.which("chromium"))
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,860"):
        options.add_argument(argument)
    driver = webdriver.Chrome(
        service=Service(executable_path=str(shutil.which("chromedriver"))), options=options
    )
    client_options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})
    try:
        server = WebServer(await Bus.open(client_options), None, client="page")
        host, port = await server.start("127.0.0.1", 0)
        async with LejonClient("didi", client_options, timeout=5.0, client="bench") as bench:
            alive = bench.bus.watch_alive(keys.alive_all)
            seen: set[str] = set()
            while len(seen) < 3:
                seen.add((await alive.get(60.0)).key)
            await asyncio.to_thread(driver.get, f"http://{host}:{port}/")
            wait = WebDriverWait(driver, TIMEOUT_S, poll_frequency=0.05)
            present = "return document.querySelectorAll('#robot-didi .presence .up').length === 3"
            await asyncio.to_thread(wait.until, lambda d: d.execute_script(present))
            await bench.submit([Translate(20000.0, power=7)])
            reports = bench.reports()
            while (await reports.get(10.0)).time_base < 10:  # full speed
                pass
            await reports.close()
            events: Subscription[EStopEvent] = bench.bus.subscribe(keys.estop_events, EStopEvent)
            motors: Subscription[MotorCommand] = bench.bus.subscribe(keys.motors, MotorCommand)
            tap = (
                "const t = performance.timeOrigin + performance.now();"
                " document.getElementById('stop').click(); return t;"
            )
            to_steerer, to_rcx = [], []
            for _ in range(args.presses):
                await asyncio.sleep(0.3)
                while motors.get_nowait() is not None:
                    pass
                tapped = asyncio.create_task(asyncio.to_thread(driver.execute_script, tap))
                braked, stopped = await asyncio.gather(brake(motors), event(events, "stopped", "rcx"))
                t0 = float(await tapped)
                to_steerer.append(braked - t0)
                to_rcx.append(stopped - t0)
                await asyncio.to_thread(driver.execute_script, "document.getElementById('stop').click()")
                await event(events, "released", "rcx")
                await bench.resume()
                await event(events, "resumed", "rcx")
            await bench.cancel(all=True)
        await server.close()
        await server.bus.close()
        with open("/proc/loadavg") as f:
            load = f.read().split()[:3]
        print(f"the page's STOP, DIDI realtime (time base 100 ms), load {' '.join(load)}:")
        print(f"  tap -> steerer's brake command   {percentiles(to_steerer)}")
        print(f"  tap -> RCX braked (its event)    {percentiles(to_rcx)}")
    finally:
        driver.quit()
        daemon.kill()
        daemon.wait(5)


if __name__ == "__main__":
    asyncio.run(main())
