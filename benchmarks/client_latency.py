"""Benchmark (prints figures, asserts nothing): `.venv/bin/python benchmarks/client_latency.py`.

Client round trips to the embedded lockstep daemon over loopback TCP, a figure from submit to its
finished event, and the drive-model core's report rate without a bus.
"""

from __future__ import annotations

import asyncio
import socket
import statistics
import time

from lejon_bus.client import LejonClient
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.common import Pose, WheelPair
from schemas.drive import SubmitPath
from schemas.figures import Translate
from schemas.steer import SteerOdometry
from services.drive_model.core import DriveModelCore
from services.runner import running_services


def _endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def _figures(samples: list[float]) -> str:
    ordered = sorted(samples)
    p99 = ordered[max(0, int(len(ordered) * 0.99) - 1)]
    return f"median {statistics.median(ordered) * 1e3:.2f} ms, p99 {p99 * 1e3:.2f} ms (n = {len(ordered)})"


async def bus_round_trips() -> None:
    endpoint = _endpoint()
    daemon = BusOptions.for_daemon(listen=(endpoint,))
    async with (
        running_services("didi", "didi", mode="lockstep", seed=1, bus=daemon),
        LejonClient("didi", BusOptions.for_client(connect=(endpoint,))) as client,
    ):
        await client.state()
        state = []
        for _ in range(500):
            start = time.perf_counter()
            await client.state()
            state.append(time.perf_counter() - start)
        print("state() round trip:                 ", _figures(state))
        accepted, finished = [], []
        for _ in range(100):
            start = time.perf_counter()
            handle = await client.submit([Translate(100.0)])
            accepted.append(time.perf_counter() - start)
            await handle.finished(10.0)
            finished.append(time.perf_counter() - start)
        print("submit() → Accepted:                ", _figures(accepted))
        print("submit → finished, TRANSLATE 100 cm:", _figures(finished), "lockstep, ~21 time bases")


def core_reports() -> None:
    core = DriveModelCore(load_profile("didi"))
    core.on_presence(steerer=True, rcx=True)
    core.submit(SubmitPath([Translate(1e6)], "far"))
    odometry = [
        SteerOdometry(i, "far", 0, i, Pose(i * 0.1, 0.0, 0.0), WheelPair(i, i), 0.0) for i in range(100_000)
    ]
    start = time.perf_counter()
    for msg in odometry:
        core.on_odometry(msg)
    elapsed = time.perf_counter() - start
    print(f"core: odometry → MotionReport         {len(odometry) / elapsed:,.0f} per s")


if __name__ == "__main__":
    asyncio.run(bus_round_trips())
    core_reports()
