"""`lejon bench submit`: a client's submit → `Accepted` and submit → `started` round trips.

The daemon (all three services, lockstep, so a figure runs as fast as the loop goes) runs in this
process on its own session; the client is a client-mode session over TCP loopback, as `lejon send`
is. Each command is a 1 cm TRANSLATE, waited on to its end before the next.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import msgspec

from lejon_bus.client import LejonClient
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.figures import Translate
from services.bench.common import Spread
from services.daemon import running_services

DEFAULT_COMMANDS = 1000
FIGURE_TIMEOUT_S = 10.0


class SubmitFigure(msgspec.Struct, frozen=True):
    accepted_median_ms: float
    accepted_p99_ms: float
    started_median_ms: float
    started_p99_ms: float


async def run(sizes: Sequence[int] = ()) -> SubmitFigure:
    """`sizes` = (commands,)."""
    commands = sizes[0] if sizes else DEFAULT_COMMANDS
    endpoint = free_endpoint()
    daemon = BusOptions.for_daemon(listen=(endpoint,))
    accepted: list[float] = []
    started: list[float] = []
    async with (
        running_services("bench-submit", "didi", mode="lockstep", seed=1, bus=daemon),
        LejonClient("bench-submit", BusOptions.for_client(connect=(endpoint,))) as client,
    ):
        await client.state()
        for _ in range(commands):
            begin = time.perf_counter()
            handle = await client.submit([Translate(1.0)])
            accepted.append(time.perf_counter() - begin)
            async for event in handle.stream(FIGURE_TIMEOUT_S):
                if event.kind == "started":
                    started.append(time.perf_counter() - begin)
            await handle.finished(FIGURE_TIMEOUT_S)
    a, s = Spread.of_seconds(accepted), Spread.of_seconds(started)
    return SubmitFigure(a.median_ms, a.p99_ms, s.median_ms, s.p99_ms)
