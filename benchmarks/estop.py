"""E-stop latency over the bus: press → motors braked, with and without the drive-model, and a
silent endpoint → stop.

Realtime, DIDI (100 ms time base), the services as processes: `lejon run --services
rcx-sim,steerer` and `lejon run --services drive-model`, the endpoint in this process (a client of
the bus). Each press is timed from its publication to (a) the steerer's braking MotorCommand on
`rcx/motors` as this process receives it, and (b) the RCX's `estop/event/rcx` `stopped`, published
by the RCX's clock at the time base where it brakes whatever it is commanded. Between presses the
endpoint releases and a client resumes. Scenarios:

1. drive-model up, a figure moving at power 7 when the first press comes;
2. the drive-model killed (SIGKILL): the resume is published on `estop/resume` as the drive-model
   would (nobody else may move the robot then);
3. a silent endpoint (timeout 0.5 s): from its last check-in + its timeout to the RCX's `stopped`.

    .venv/bin/python benchmarks/estop.py [--presses 30]
"""

from __future__ import annotations

import argparse
import asyncio
import os
import signal
import time

from processes import lejon_run, percentiles

from lejon_bus.bridge import Bus, Subscription
from lejon_bus.client import LejonClient
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.estop import EStopCheckIn, EStopEvent, EStopResume
from schemas.figures import Translate
from schemas.rcx import MotorCommand

TIMEOUT_S = 10.0
SILENT_TIMEOUT_S = 0.5


async def event(events: Subscription[EStopEvent], kind: str, service: str) -> float:
    async with asyncio.timeout(TIMEOUT_S):
        while True:
            e = await events.get(TIMEOUT_S)
            if e.kind == kind and e.service == service:
                return time.perf_counter()


async def brake(motors: Subscription[MotorCommand]) -> float:
    async with asyncio.timeout(TIMEOUT_S):
        while True:
            command = await motors.get(TIMEOUT_S)
            if all(m.mode == "stop" for m in command.motors):
                return time.perf_counter()


async def presses(
    bus: Bus, keys: Keys, n: int, resume: LejonClient | None
) -> tuple[list[float], list[float]]:
    events: Subscription[EStopEvent] = bus.subscribe(keys.estop_events, EStopEvent)
    motors: Subscription[MotorCommand] = bus.subscribe(keys.motors, MotorCommand)
    endpoint = keys.estop_endpoint("bench")
    bus.publish(endpoint, EStopCheckIn("bench", 5.0))
    steerer, rcx = [], []
    for _ in range(n):
        await asyncio.sleep(0.05)
        while motors.get_nowait() is not None:
            pass
        t0 = time.perf_counter()
        bus.publish(endpoint, EStopCheckIn("bench", 5.0, pressed=True))
        braked, stopped = await asyncio.gather(brake(motors), event(events, "stopped", "rcx"))
        steerer.append(braked - t0)
        rcx.append(stopped - t0)
        bus.publish(endpoint, EStopCheckIn("bench", 5.0))
        await event(events, "released", "rcx")
        if resume is not None:
            await resume.resume()
        else:
            bus.publish(keys.estop_resume, EStopResume("bench"))
        await event(events, "resumed", "rcx")
    bus.publish(endpoint, EStopCheckIn("bench", 5.0, leave=True))
    await events.close()
    await motors.close()
    return steerer, rcx


async def silent(bus: Bus, keys: Keys, n: int) -> list[float]:
    events: Subscription[EStopEvent] = bus.subscribe(keys.estop_events, EStopEvent)
    late = []
    for i in range(n):
        name = f"silent{i}"
        for _ in range(3):
            bus.publish(keys.estop_endpoint(name), EStopCheckIn(name, SILENT_TIMEOUT_S))
            last = time.perf_counter()
            await asyncio.sleep(SILENT_TIMEOUT_S / 4)
        stopped = await event(events, "stopped", "rcx")
        late.append(stopped - (last + SILENT_TIMEOUT_S))
        bus.publish(keys.estop_endpoint(name), EStopCheckIn(name, SILENT_TIMEOUT_S, leave=True))
        bus.publish(keys.estop_resume, EStopResume("bench"))
        await event(events, "resumed", "rcx")
    await events.close()
    return late


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--presses", type=int, default=30)
    args = parser.parse_args()
    endpoint, robot = free_endpoint(), "estop-bench"
    keys = Keys(robot)
    common = ("--robot", robot, "--mode", "realtime", "--seed", "3")
    robot_side = lejon_run("--services", "rcx-sim,steerer", "--listen", endpoint, *common)
    drive_model = lejon_run("--services", "drive-model", "--connect", endpoint, *common)
    try:
        options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})
        async with LejonClient(robot, options, timeout=5.0, client="bench") as client:
            alive = client.bus.watch_alive(keys.alive_all)
            seen: set[str] = set()
            while len(seen) < 3:
                seen.add((await alive.get(60.0)).key)
            await asyncio.sleep(0.5)
            await client.submit([Translate(20000.0, power=7)])
            reports = client.reports()
            while (await reports.get(10.0)).time_base < 10:  # full speed
                pass
            await reports.close()
            up = await presses(client.bus, keys, args.presses, client)
            os.kill(drive_model.pid, signal.SIGKILL)
            drive_model.wait(5)
            down = await presses(client.bus, keys, args.presses, None)
            late = await silent(client.bus, keys, max(5, args.presses // 3))
        with open("/proc/loadavg") as f:
            load = f.read().split()[:3]
        print(f"e-stop over the bus, DIDI realtime (time base 100 ms), load {' '.join(load)}:")
        print(f"  press -> steerer's brake command   {percentiles([1000 * v for v in up[0]])}")
        print(f"  press -> RCX braked (its event)    {percentiles([1000 * v for v in up[1]])}")
        print(f"  drive-model killed: steerer        {percentiles([1000 * v for v in down[0]])}")
        print(f"  drive-model killed: RCX braked     {percentiles([1000 * v for v in down[1]])}")
        print(
            f"  silent endpoint ({SILENT_TIMEOUT_S:g} s): RCX braked after its timeout + "
            f"{percentiles([1000 * v for v in late])}"
        )
    finally:
        for proc in (robot_side, drive_model):
            proc.kill()
            proc.wait(5)


if __name__ == "__main__":
    asyncio.run(main())
