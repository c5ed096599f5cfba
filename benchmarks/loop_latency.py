"""Per-sample loop latency: SensorSample published → the steerer's MotorCommand of that seq received.

This script plays the RCX: it publishes one sample per time base (paced, as the RCX does) while the
steerer drives a long TRANSLATE, and times each round trip. The steerer runs in this process on
the same session ("in-process") or as a `lejon run --services steerer` process over TCP loopback
("separate processes"). A third figure: lockstep throughput of the whole system in one process.

    .venv/bin/python benchmarks/loop_latency.py [--samples 200] [--period-ms 100]
"""

from __future__ import annotations

import argparse
import asyncio
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

from lejon_bus.bridge import Bus
from lejon_bus.figures import plan
from lejon_bus.keys import Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.drive import MotionEvent, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import MotorCommand, SensorSample
from schemas.steer import SteerMove, SteerSetup
from services.runner import running_services
from services.steerer.service import SteererService

ROOT = Path(__file__).resolve().parents[1]
PROFILE = load_profile("didi")


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


async def round_trips(bus: Bus, keys: Keys, samples: int, period_s: float) -> list[float]:
    motors = bus.subscribe(keys.motors, MotorCommand)
    presence = bus.watch_alive(keys.alive("steerer"))
    await presence.get(20.0)  # the steerer declares its token after its subscriptions
    bus.publish(keys.steer_command, SteerSetup("bench", 0, plan(Translate(1.0e5), PROFILE)))
    bus.publish(keys.steer_command, SteerMove("bench", 0))
    async with asyncio.timeout(20):
        while True:  # sample 0 until the steerer answers it moving (its first answer may be idle)
            bus.publish(keys.sensors, SensorSample(0, 0.0, 0, 0))
            if not (await motors.get(5.0)).idle:
                break
    while motors.get_nowait() is not None:
        pass
    loop = asyncio.get_running_loop()
    times: list[float] = []
    deadline = loop.time()
    sign = -1 if PROFILE.sensors_count_backward else 1
    for seq in range(1, samples + 1):
        deadline += period_s
        await asyncio.sleep(max(0.0, deadline - loop.time()))
        ticks = sign * 5 * seq
        started = time.perf_counter()
        bus.publish(keys.sensors, SensorSample(seq, seq * PROFILE.time_base_ms, ticks, ticks))
        while (command := await motors.get(5.0)).seq != seq:
            pass
        times.append(time.perf_counter() - started)
        assert not command.idle
    await motors.close()
    return times


def summary(name: str, times: list[float]) -> str:
    ms = sorted(t * 1000 for t in times)
    p = statistics.quantiles(ms, n=100, method="inclusive")
    return (
        f"{name:34} n={len(ms):4}  median {statistics.median(ms):6.3f} ms  p90 {p[89]:6.3f} ms  "
        f"p99 {p[98]:6.3f} ms  max {ms[-1]:6.3f} ms"
    )


async def in_process(samples: int, period_s: float) -> list[float]:
    keys = Keys("bench-a")
    async with await Bus.open(BusOptions.for_daemon(listen=(free_endpoint(),))) as bus:
        SteererService(bus, keys, PROFILE).start()
        return await round_trips(bus, keys, samples, period_s)


async def separate(samples: int, period_s: float) -> list[float]:
    keys = Keys("bench-b")
    endpoint = free_endpoint()
    async with await Bus.open(BusOptions.for_daemon(listen=(endpoint,))) as bus:
        args = ["run", "--services", "steerer", "--robot", keys.robot, "--connect", endpoint]
        proc = subprocess.Popen(
            [sys.executable, "-m", "services.cli.main", *args, "--log-level", "WARNING"], cwd=ROOT
        )
        try:
            return await round_trips(bus, keys, samples, period_s)
        finally:
            proc.terminate()
            proc.wait(5)


async def lockstep_throughput(distance_cm: float) -> tuple[int, float]:
    """Steps per second of a whole lockstep figure: rcx-sim ↔ steerer ↔ drive-model, one process."""
    keys = Keys("bench-c")
    endpoint = free_endpoint()
    async with (
        running_services(keys.robot, PROFILE, mode="lockstep", bus=BusOptions.for_daemon(listen=(endpoint,))),
        await Bus.open(BusOptions.for_client(connect=(endpoint,))) as client,
    ):
        finished = client.subscribe(keys.event("finished"), MotionEvent)
        async with asyncio.timeout(10):
            while (await client.alive(keys.alive_all)) != {
                keys.alive(s) for s in ("drive-model", "steerer", "rcx-sim")
            }:
                await asyncio.sleep(0.05)
        started = time.perf_counter()
        await client.query(keys.submit, SubmitPath([Translate(distance_cm)]), SubmitReply, timeout=5)
        event = await finished.get(120)
        elapsed = time.perf_counter() - started
        assert event.seq is not None
        return event.seq, elapsed


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--samples", type=int, default=200)
    parser.add_argument("--period-ms", type=float, default=float(PROFILE.time_base_ms))
    args = parser.parse_args()
    period = args.period_ms / 1000
    print(f"sample → motor command round trip, paced every {args.period_ms:g} ms (DIDI's time base: 100 ms)")
    print(summary("in-process (one session)", await in_process(args.samples, period)))
    print(summary("separate processes (TCP loopback)", await separate(args.samples, period)))
    steps, elapsed = await lockstep_throughput(5000.0)
    print(
        f"lockstep, all services in one process: {steps} steps in {elapsed:.2f} s"
        f" = {steps / elapsed:,.0f} steps/s"
    )


if __name__ == "__main__":
    asyncio.run(main())
