"""`lejon bench lockstep`: time bases per second of one robot in lockstep, beside zenoh's own limit.

- `in-process`: the harness (`services.harness.lockstep.simulate`), steerer core and simulated RCX, no bus;
- `one-process`: the three services on one session in this process, a client submits the figure;
- `three-processes`: one `lejon run --mode lockstep` process per service, meshed as peers;
- `zenoh-floor`: a bare zenoh-python ping-pong through an asyncio loop on one session, the same
  two loop wake-ups per round trip as a lockstep step (sample → steerer, command → RCX): the most
  a lockstep loop over this bus can reach here (the issue's reference for its targets);
- `zenoh-floor-processes`: the same ping-pong with the echo in a second process, peers over TCP
  loopback (two TCP hops per round trip, as the sample → command round trip across processes);
- `zenoh-floor-router`: both ends as clients of a `lejon router` process (four TCP hops).
  The two cross-process floors are information beside `three-processes`, not a target.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from typing import Literal, get_args

import msgspec
import zenoh

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from lejon_bus.kinematics import Constants
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions, open_session
from schemas.drive import MotionEvent, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.profile import DriveParameters
from services.bench import pong
from services.bench.common import processes
from services.daemon import running_services
from services.harness.lockstep import simulate

Topology = Literal[
    "in-process",
    "one-process",
    "three-processes",
    "zenoh-floor",
    "zenoh-floor-processes",
    "zenoh-floor-router",
]
TOPOLOGIES: tuple[Topology, ...] = get_args(Topology)
DEFAULT_TIME_BASES = 3000
REPEATS = 3
"""Each topology drives its figure this many times and keeps the best rate: a burst of another
process's load on a shared machine hits one run, not the figure."""
READY_TIMEOUT_S = 30.0
POWER = 5


class LockstepFigure(msgspec.Struct, frozen=True):
    topology: str
    time_bases_per_s: float


def figure_for(profile: DriveParameters, time_bases: int) -> Translate:
    """A TRANSLATE at P5 that lasts about `time_bases` time bases."""
    ticks_per_cm = Constants.of(profile).tpc
    return Translate(max(1.0, time_bases * profile.velocity_vector[POWER] / ticks_per_cm), power=POWER)


def in_process(time_bases: int) -> float:
    profile = load_profile("didi")
    simulate(profile, [Translate(1.0)], seed=1)  # load the compiled kernel first
    best = 0.0
    for _ in range(REPEATS):
        started = time.perf_counter()
        result = simulate(profile, [figure_for(profile, time_bases)], seed=1)
        best = max(best, result.steps / (time.perf_counter() - started))
    return best


async def _drive(client: Bus, keys: Keys, figure: Translate) -> float:
    """Wait for the three services; REPEATS times submit the figure and time it to its `finished`
    event (the RCX's sample count between two ends is the figure's time bases); the best rate."""
    finished = client.subscribe(keys.event("finished"), MotionEvent)
    wanted = {keys.alive(s) for s in ("drive-model", "steerer", "rcx-sim")}
    async with asyncio.timeout(READY_TIMEOUT_S):
        while await client.alive(keys.alive_all) != wanted:
            await asyncio.sleep(0.05)
    best, last = 0.0, 0
    for _ in range(REPEATS):
        started = time.perf_counter()
        await client.query(keys.submit, SubmitPath([figure]), SubmitReply, timeout=5.0)
        event = await finished.get(READY_TIMEOUT_S + 600.0)
        elapsed = time.perf_counter() - started
        assert event.seq is not None
        best, last = max(best, (event.seq - last) / elapsed), event.seq
    await finished.close()
    return best


async def one_process(time_bases: int) -> float:
    keys = Keys("bench-lockstep-a")
    endpoint = free_endpoint()
    profile = load_profile("didi")
    async with (
        running_services(
            keys.robot, profile, mode="lockstep", seed=1, bus=BusOptions.for_daemon(listen=(endpoint,))
        ),
        Bus(BusOptions.for_client(connect=(endpoint,))) as client,
    ):
        return await _drive(client, keys, figure_for(profile, time_bases))


async def three_processes(time_bases: int) -> float:
    keys = Keys("bench-lockstep-b")
    endpoint = free_endpoint()
    common: tuple[str, ...] = (
        "--robot",
        keys.robot,
        "--mode",
        "lockstep",
        "--seed",
        "1",
        "--log-level",
        "ERROR",
    )
    with processes() as procs:
        procs.lejon("run", "--services", "rcx-sim", "--listen", endpoint, *common)
        options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})
        async with Bus(options) as client:
            for service in ("steerer", "drive-model"):
                procs.lejon("run", "--services", service, "--connect", endpoint, *common)
            return await _drive(client, keys, figure_for(load_profile("didi"), time_bases))


PAYLOAD = b"x" * 64


async def _ping(session: zenoh.Session, round_trips: int) -> float:
    """Round trips per second from this session's loop: ping put → pong received on the loop, the
    best of REPEATS runs after a warm-up. The far end (this session or another process) answers
    `pong.PING` on `pong.PONG`; it is waited for (pinged every 50 ms) up to READY_TIMEOUT_S."""
    loop = asyncio.get_running_loop()
    ping = session.declare_publisher(pong.PING, congestion_control=zenoh.CongestionControl.BLOCK)
    waiter: list[asyncio.Future[None]] = [loop.create_future()]

    def answered() -> None:
        if not waiter[0].done():
            waiter[0].set_result(None)

    answers = session.declare_subscriber(pong.PONG, lambda s: loop.call_soon_threadsafe(answered))
    async with asyncio.timeout(READY_TIMEOUT_S):
        while not waiter[0].done():
            ping.put(PAYLOAD)
            await asyncio.wait([waiter[0]], timeout=0.05)

    async def timed(count: int) -> float:
        started = time.perf_counter()
        for _ in range(count):
            waiter[:] = [loop.create_future()]
            ping.put(PAYLOAD)
            async with asyncio.timeout(5.0):
                await waiter[0]
        return count / (time.perf_counter() - started)

    await timed(100)  # warm up
    rate = max([await timed(round_trips) for _ in range(REPEATS)])
    answers.undeclare()  # type: ignore[no-untyped-call]
    ping.undeclare()  # type: ignore[no-untyped-call]
    return rate


async def zenoh_floor(round_trips: int) -> float:
    """Round trips per second: ping → (zenoh thread → loop) → pong → (zenoh thread → loop), all
    on one session (the issue's reference for the lockstep targets)."""
    loop = asyncio.get_running_loop()
    session = await asyncio.to_thread(open_session, BusOptions.for_daemon(listen=(free_endpoint(),)))
    try:
        echo = session.declare_publisher(pong.PONG, congestion_control=zenoh.CongestionControl.BLOCK)
        echoing = session.declare_subscriber(  # kept referenced for the whole run
            pong.PING, lambda s: loop.call_soon_threadsafe(echo.put, s.payload.to_bytes())
        )
        rate = await _ping(session, round_trips)
        echoing.undeclare()  # type: ignore[no-untyped-call]
        return rate
    finally:
        await asyncio.to_thread(session.close)


async def zenoh_floor_processes(round_trips: int, router: bool = False) -> float:
    """The same ping-pong with the echo in another process (`python -m services.bench.pong`), as
    peers over TCP loopback, or (`router`) both as clients of a `lejon router` process: zenoh's
    own limit for a lockstep loop across processes (two TCP hops per round trip, four through the
    router), beside which `three-processes` is judged."""
    endpoint = free_endpoint()
    with processes() as procs:
        if router:
            procs.lejon("router", "--listen", endpoint)
            options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})
            procs.python("services.bench.pong", "--connect", endpoint)
        else:
            options = BusOptions.for_daemon(listen=(endpoint,))
            procs.python("services.bench.pong", "--connect", endpoint, "--zenoh-mode", "peer")
        session = await asyncio.to_thread(open_session, options)
        try:
            return await _ping(session, round_trips)
        finally:
            await asyncio.to_thread(session.close)


async def run(sizes: Sequence[int] = ()) -> list[LockstepFigure]:
    """`sizes` = (time bases,) per topology (also the floor's round trips)."""
    n = sizes[0] if sizes else DEFAULT_TIME_BASES
    figures = [LockstepFigure("in-process", await asyncio.to_thread(in_process, n))]
    figures.append(LockstepFigure("one-process", await one_process(n)))
    figures.append(LockstepFigure("three-processes", await three_processes(n)))
    figures.append(LockstepFigure("zenoh-floor", await zenoh_floor(n)))
    figures.append(LockstepFigure("zenoh-floor-processes", await zenoh_floor_processes(n)))
    figures.append(LockstepFigure("zenoh-floor-router", await zenoh_floor_processes(n, router=True)))
    return figures
