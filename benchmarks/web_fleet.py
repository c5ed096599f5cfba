"""Benchmark (prints figures, asserts nothing): `.venv/bin/python benchmarks/web_fleet.py`.

`lejon web --all` showing a fleet of ROBOTS robots at 10 reports/s each in headless Chromium:
DAEMONS of them are real `lejon run --mode realtime` daemons (each driving a long path of
curves), the rest come from a bounded synthetic publisher in this process, which publishes on the
documented keys what a moving robot publishes (MotionReport on `drive/report` and TruthPose on
`rcx/truth`, 10 Hz each, liveliness tokens `alive/<service>`, a `drive/state` queryable).

This process is the zenoh router (client-mode `lejon web`, peer daemons connect to it); its own
subscriber stamps each report when it is seen on the bus. The page records, for every robot update
it draws, the report drawn and the time of the frame (`window.lejonDrawn`), so the delay is
"seen on the bus → drawn on the page", on the same wall clock. CPU is read from /proc over the
measured window (utime + stime, % of one core): the web server, Chromium (the driver's process
tree), this publisher, and the daemons.

Options: --robots N (100), --daemons K (4), --fleet F (0: F real robots in one `lejon run --robots`
process, the fleet of `lejon bench fleet`), --seconds S (20). Needs chromium + chromedriver.
`--robots 100 --daemons 0 --fleet 100` shows 100 real simulated robots and no synthetic one.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import functools
import math
import os
import shutil
import signal
import statistics
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

from lejon_bus.bridge import Bus, Raw
from lejon_bus.client import LejonClient
from lejon_bus.codec import decode
from lejon_bus.keys import SERVICES, Keys
from lejon_bus.net import free_port
from lejon_bus.session import BusOptions
from schemas.common import Pose
from schemas.drive import CurrentFigure, DriveState, MotionReport
from schemas.figures import Curve
from schemas.rcx import TruthPose

LEJON = str(Path(sys.executable).with_name("lejon"))
RATE_HZ = 10.0
CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int) -> float:
    try:
        fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / CLOCK_TICKS


def descendants(pid: int) -> list[int]:
    """`pid` and every process below it (from /proc's parent ids)."""
    children: dict[int, list[int]] = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError, IndexError, ValueError):
                ppid = int((entry / "stat").read_text().rsplit(")", 1)[1].split()[1])
                children.setdefault(ppid, []).append(int(entry.name))
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        todo += children.get(p, [])
    return out


class Cpu:
    """CPU seconds of a set of processes between `start()` and `stop()`, as % of one core."""

    def __init__(self, pids: list[int]) -> None:
        self.pids = pids
        self.t0 = self.c0 = 0.0

    def start(self) -> None:
        self.t0, self.c0 = time.monotonic(), sum(cpu_seconds(p) for p in self.pids)

    def stop(self) -> float:
        return 100.0 * (sum(cpu_seconds(p) for p in self.pids) - self.c0) / (time.monotonic() - self.t0)


def percentile(ordered: list[float], q: float) -> float:
    return ordered[min(len(ordered) - 1, max(0, math.ceil(len(ordered) * q) - 1))]


def figures_of(samples: list[float]) -> str:
    ordered = sorted(samples)
    if not ordered:
        return "no samples"
    return (
        f"median {statistics.median(ordered):.1f} ms, p99 {percentile(ordered, 0.99):.1f} ms, "
        f"max {ordered[-1]:.1f} ms (n = {len(ordered)})"
    )


class Synthetic:
    """Robots that exist only as what they publish: bounded by `robots` and the run's length."""

    def __init__(self, bus: Bus, robots: list[str]) -> None:
        self.bus = bus
        self.robots = robots
        self.time_base = {r: 0 for r in robots}
        for robot in robots:
            keys = Keys(robot)
            for service in SERVICES:
                bus.declare_token(keys.alive(service))
            bus.serve_empty(keys.state, functools.partial(self.state, robot))

    def pose(self, robot: str) -> Pose:
        i, k = self.robots.index(robot), self.time_base[robot]
        angle = 2 * math.pi * k / 120.0  # one lap of a 20 cm circle every 12 s
        cx, cy = (i % 10) * 60.0, (i // 10) * 60.0
        return Pose(cx + 20 * math.sin(angle), cy + 20 * (1 - math.cos(angle)), math.degrees(angle))

    def state(self, robot: str) -> DriveState:
        pose = self.pose(robot)
        return DriveState("MOVING", CurrentFigure("syn", 0, Curve(20.0, 36000.0)), [], pose, pose, True, True)

    async def run(self, until: float) -> None:
        """10 Hz per robot, spread over the period in slices, until the monotonic time `until`."""
        slices = 10
        period = 1.0 / RATE_HZ / slices
        next_at = time.monotonic()
        k = 0
        while time.monotonic() < until:
            for robot in self.robots[k % slices :: slices]:
                keys, pose = Keys(robot), self.pose(robot)
                tb = self.time_base[robot]
                self.bus.publish(keys.report, MotionReport("syn", 0, tb, "MOVING", pose, pose, 0.0, 0.0))
                shifted = Pose(pose.x_cm + 1.0, pose.y_cm - 1.0, pose.theta_deg)
                self.bus.publish(keys.truth, TruthPose(tb, tb * 100.0, shifted))
                self.time_base[robot] = tb + 1
            k += 1
            next_at += period
            await asyncio.sleep(max(0.0, next_at - time.monotonic()))


@contextlib.contextmanager
def processes(
    commands: list[list[str]], stdout: int = subprocess.DEVNULL
) -> Iterator[list[subprocess.Popen[bytes]]]:
    started = [subprocess.Popen(c, stdout=stdout) for c in commands]
    try:
        yield started
    finally:
        for p in started:
            p.send_signal(signal.SIGTERM)
        for p in started:
            try:
                p.wait(timeout=5)
            except subprocess.TimeoutExpired:
                p.kill()


def browser(url: str) -> tuple[Any, int]:
    from selenium import webdriver
    from selenium.webdriver.chrome.service import Service

    options = webdriver.ChromeOptions()
    options.binary_location = str(shutil.which("chromium"))
    for argument in ("--headless=new", "--no-sandbox", "--disable-dev-shm-usage", "--window-size=1280,860"):
        options.add_argument(argument)
    service = Service(executable_path=str(shutil.which("chromedriver")))
    driver = webdriver.Chrome(service=service, options=options)
    try:
        driver.get(url)
    except Exception:
        driver.quit()
        raise
    assert service.process is not None
    return driver, service.process.pid


async def main(args: argparse.Namespace) -> None:
    router = f"tcp/127.0.0.1:{free_port()}"
    http = free_port()
    daemons = [f"d{k:02d}" for k in range(args.daemons)]
    fleet_robots = [f"f{k:03d}" for k in range(args.fleet)]
    synthetic = [f"s{k:03d}" for k in range(args.robots - args.daemons - args.fleet)]
    bus = await Bus.open(BusOptions(role="daemon", mode="router", listen=(router,)))
    seen: dict[tuple[str, str, int, int], float] = {}

    def on_report(raw: Raw) -> None:
        report = decode(raw.payload, MotionReport)
        robot = raw.key.split("/")[1]
        seen[(robot, report.command_id, report.figure_index, report.time_base)] = time.time() * 1000.0

    reports = bus.subscribe_raw("lejon/*/drive/report", capacity=65536)
    bus.handle(reports, on_report, "seen")
    fleet = Synthetic(bus, synthetic)
    commands = [
        [
            LEJON,
            "run",
            "--robot",
            r,
            "--mode",
            "realtime",
            "--seed",
            str(i),
            "--connect",
            router,
            "--log-level",
            "WARNING",
        ]
        for i, r in enumerate(daemons)
    ]
    if fleet_robots:  # one process, one session, every robot its own keys and services
        robots = ",".join(fleet_robots)
        fleet_command = [LEJON, "run", "--robots", robots, "--mode", "realtime", "--connect", router]
        commands.append([*fleet_command, "--log-level", "WARNING"])
    web = [LEJON, "web", "--all", "--listen", f"127.0.0.1:{http}", "--connect", router]
    with processes(commands) as daemon_procs, processes([web], subprocess.PIPE) as (web_proc,):
        assert web_proc.stdout is not None
        async with asyncio.timeout(30.0):  # it prints its address once it serves
            line = await asyncio.to_thread(web_proc.stdout.readline)
        if not line.startswith(b"lejon web: http://"):
            raise SystemExit(f"lejon web did not start: {line!r}")
        for robot in daemons + fleet_robots:  # each drives laps of a 40 cm circle for the whole run
            async with LejonClient(robot, BusOptions.for_client(connect=(router,)), timeout=10.0) as client:
                for _ in range(100):
                    with contextlib.suppress(Exception):
                        await client.state()
                        break
                    await asyncio.sleep(0.1)
                await client.submit([Curve(40.0, 360.0)] * 20)
        run_until = time.monotonic() + args.seconds + 30.0
        publisher = asyncio.create_task(fleet.run(run_until))
        driver, driver_pid = await asyncio.to_thread(browser, f"http://127.0.0.1:{http}/")
        try:
            shown = f"document.querySelectorAll('.robot').length >= {args.robots}"
            for _ in range(200):
                if await asyncio.to_thread(driver.execute_script, f"return {shown}"):
                    break
                await asyncio.sleep(0.1)
            await asyncio.sleep(2.0)  # past the first snapshot
            reset = "lejonDrawn = []; lejonUpdates = 0; lejonFrames = {count: 0, ms: 0, max: 0, redraws: 0}"
            await asyncio.to_thread(driver.execute_script, reset)
            cpus = {
                "web server": Cpu([web_proc.pid]),
                "Chromium": Cpu(descendants(driver_pid)),
                "publisher + router (this process)": Cpu([os.getpid()]),
                f"{args.daemons} daemons + a fleet of {args.fleet}": Cpu([p.pid for p in daemon_procs]),
            }
            for cpu in cpus.values():
                cpu.start()
            seen_before = len(seen)
            t0 = time.monotonic()
            await asyncio.sleep(args.seconds)
            elapsed = time.monotonic() - t0
            load = {name: cpu.stop() for name, cpu in cpus.items()}
            seen_in_window = len(seen) - seen_before
            drawn = await asyncio.to_thread(driver.execute_script, "return window.lejonDrawn")
            messages = await asyncio.to_thread(driver.execute_script, "return window.lejonUpdates")
            frames = await asyncio.to_thread(driver.execute_script, "return window.lejonFrames")
            robots_shown = await asyncio.to_thread(
                driver.execute_script,
                "return document.querySelectorAll('.robot').length",
            )
        finally:
            await asyncio.to_thread(driver.quit)
            publisher.cancel()
            with contextlib.suppress(asyncio.CancelledError):
                await publisher
    await bus.close()

    bus_to_page = []
    server_to_page = []
    for robot, command_id, index, time_base, rx_ms, drawn_ms in drawn:  # in the order drawn
        at = seen.get((robot, command_id, index, time_base))
        if at is not None:
            bus_to_page.append(drawn_ms - at)
        server_to_page.append(drawn_ms - rx_ms)
    quarter = len(bus_to_page) // 4
    print(f"machine: {os.cpu_count()} cores, load average {os.getloadavg()[0]:.1f} (other jobs included)")
    print(
        f"lejon web --all, {robots_shown} robots shown: {args.daemons} `lejon run` realtime daemons + "
        f"a fleet of {args.fleet} in one `lejon run --robots` + ",
        end="",
    )
    print(f"{len(synthetic)} synthetic robots, {elapsed:.0f} s measured")
    print(f"reports seen on the bus: {seen_in_window / elapsed:.0f}/s; ", end="")
    rate = len(drawn) / elapsed
    print(f"page: {messages / elapsed:.1f} WebSocket messages/s, {rate:.0f} robot updates drawn/s")
    mean = frames["ms"] / max(1, frames["count"])
    fps = frames["count"] / elapsed
    print(f"page frames: {fps:.1f}/s, drawing {mean:.1f} ms each (max {frames['max']:.1f} ms), ", end="")
    print(f"{frames['redraws']} whole redraws of the tracks")
    print(f"delay report seen on the bus -> drawn on the page: {figures_of(bus_to_page)}")
    print(f"delay report received by the server -> drawn:      {figures_of(server_to_page)}")
    if quarter:
        first, last = bus_to_page[:quarter], bus_to_page[-quarter:]
        print(
            f"falling behind? median delay of the first quarter {statistics.median(first):.1f} ms, ", end=""
        )
        print(f"of the last quarter {statistics.median(last):.1f} ms")
    for name, percent in load.items():
        print(f"CPU {name}: {percent:.0f}% of one core")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--robots", type=int, default=100)
    parser.add_argument("--daemons", type=int, default=4)
    parser.add_argument("--fleet", type=int, default=0)
    parser.add_argument("--seconds", type=float, default=20.0)
    arguments = parser.parse_args()
    if not 0 <= arguments.daemons <= arguments.robots:
        parser.error("--daemons must be from 0 to --robots")
    asyncio.run(asyncio.wait_for(main(arguments), arguments.seconds + 180.0))
