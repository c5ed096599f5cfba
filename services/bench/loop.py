"""`lejon bench loop`: sample k published → the steerer's motor command of k received, paced.

The benchmark plays the RCX: it publishes one SensorSample per time base on the wall clock while
the steerer drives a long TRANSLATE, and times each round trip. A command is a missed deadline
when it arrives after the next sample is due (later than one time base). Topologies:

- `one-process`: steerer and drive-model on the benchmark's own session;
- `three-processes`: the benchmark (the RCX), a `lejon run --services steerer` and a
  `lejon run --services drive-model` process, meshed as peers over TCP loopback;
- `router`: the same three as zenoh clients of a bare router process (`lejon router`).
"""

from __future__ import annotations

import asyncio
import contextlib
import time
from collections.abc import AsyncIterator, Sequence
from typing import Literal, get_args

import msgspec

from lejon_bus.bridge import Bus
from lejon_bus.figures import plan
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.figures import Translate
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, SensorSample
from schemas.steer import SteerMove, SteerSetup
from services.bench.common import Processes, Spread, processes
from services.drive_model.service import DriveModelService
from services.steerer.service import SteererService

Topology = Literal["one-process", "three-processes", "router"]
TOPOLOGIES: tuple[Topology, ...] = get_args(Topology)
TIME_BASES_MS = (100, 10)
DEFAULT_SAMPLES = {100: 200, 10: 1000}
"""Samples per (topology, time base) at the default size: 20 s and 10 s of pacing."""
READY_TIMEOUT_S = 30.0
REPLY_TIMEOUT_S = 5.0


class LoopFigure(msgspec.Struct, frozen=True):
    topology: str
    time_base_ms: int
    median_ms: float
    p99_ms: float
    max_ms: float
    missed_share: float


async def round_trips(
    bus: Bus, keys: Keys, profile: DriveParameters, samples: int, period_s: float
) -> list[float]:
    """Play the RCX for `samples` paced samples; the round trip of each (seconds)."""
    motors = bus.subscribe(keys.motors, MotorCommand)
    presence = bus.watch_alive(keys.alive("steerer"))
    await presence.get(READY_TIMEOUT_S)  # the steerer declares its token after its subscriptions
    await presence.close()
    bus.publish(keys.steer_command, SteerSetup("bench", 0, plan(Translate(20_000.0), profile)))
    bus.publish(keys.steer_command, SteerMove("bench", 0))
    async with asyncio.timeout(READY_TIMEOUT_S):
        while True:  # sample 0 until the steerer answers it moving (its first answer may be idle)
            bus.publish(keys.sensors, SensorSample(0, 0.0, 0, 0))
            if not (await motors.get(REPLY_TIMEOUT_S)).idle:
                break
    while motors.get_nowait() is not None:
        pass
    loop = asyncio.get_running_loop()
    times: list[float] = []
    deadline = loop.time()
    sign = -1 if profile.sensors_count_backward else 1
    for seq in range(1, samples + 1):
        deadline += period_s
        await asyncio.sleep(max(0.0, deadline - loop.time()))
        ticks = sign * 5 * seq
        started = time.perf_counter()
        bus.publish(keys.sensors, SensorSample(seq, seq * float(profile.time_base_ms), ticks, ticks))
        while (await motors.get(REPLY_TIMEOUT_S)).seq != seq:
            pass
        times.append(time.perf_counter() - started)
    await motors.close()
    return times


@contextlib.asynccontextmanager
async def topology_bus(topology: Topology, keys: Keys, procs: Processes) -> AsyncIterator[Bus]:
    """The benchmark's session with steerer and drive-model running in the given topology."""
    robot = ("--robot", keys.robot, "--log-level", "ERROR")
    if topology == "one-process":
        async with Bus(BusOptions.for_daemon(listen=(free_endpoint(),))) as bus:
            SteererService(bus, keys, load_profile("didi")).start()
            DriveModelService(bus, keys, load_profile("didi")).start()
            yield bus
        return
    endpoint = free_endpoint()
    link: tuple[str, ...]
    if topology == "three-processes":
        options = BusOptions.for_daemon(listen=(endpoint,))
        link = ("--connect", endpoint)
    else:
        procs.lejon("router", "--listen", endpoint)
        options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})
        link = ("--zenoh-mode", "client", "--connect", endpoint)
    async with Bus(options) as bus:
        procs.lejon("run", "--services", "steerer", *robot, *link)
        procs.lejon("run", "--services", "drive-model", *robot, *link)
        yield bus


async def measure(topology: Topology, time_base_ms: int, samples: int) -> LoopFigure:
    period_s = time_base_ms / 1000.0
    keys = Keys(f"bench-loop-{topology}-{time_base_ms}")
    with processes() as procs:
        async with topology_bus(topology, keys, procs) as bus:
            times = await round_trips(bus, keys, load_profile("didi"), samples, period_s)
    spread = Spread.of_seconds(times)
    missed = sum(1 for t in times if t > period_s) / len(times)
    return LoopFigure(topology, time_base_ms, spread.median_ms, spread.p99_ms, spread.max_ms, missed)


async def run(sizes: Sequence[int] = ()) -> list[LoopFigure]:
    """Every topology at both time bases; `sizes` = (samples,) overrides the samples per run."""
    figures = []
    for time_base_ms in TIME_BASES_MS:
        samples = sizes[0] if sizes else DEFAULT_SAMPLES[time_base_ms]
        for topology in TOPOLOGIES:
            figures.append(await measure(topology, time_base_ms, samples))
    return figures
