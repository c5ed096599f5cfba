"""Client tests: real zenoh sessions on loopback, on free ports (never 7447)."""

from __future__ import annotations

from collections.abc import AsyncIterator

import pytest
import pytest_asyncio

from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from services.daemon import running_services


@pytest.fixture
def endpoint() -> str:
    """A loopback endpoint on a port that was free a moment ago."""
    return free_endpoint()


@pytest.fixture
def seed() -> int:
    """The simulated robot's seed of the `daemon` fixture (the harness must use the same)."""
    return 7


@pytest_asyncio.fixture
async def daemon(endpoint: str, seed: int) -> AsyncIterator[BusOptions]:
    """The embedded daemon (all three services, DIDI) in lockstep on `endpoint`; yields client options."""
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with running_services("didi", "didi", mode="lockstep", seed=seed, bus=options):
        yield BusOptions.for_client(connect=(endpoint,))


@pytest_asyncio.fixture
async def realtime(endpoint: str, seed: int) -> AsyncIterator[BusOptions]:
    """The same on the wall clock, for the tests that race a figure against the wall clock (a
    lease's ttl, a CLI's session opening): in lockstep 200 m take about a second, 20 m a tenth,
    which a loaded test can let run out first."""
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with running_services("didi", "didi", mode="realtime", seed=seed, bus=options):
        yield BusOptions.for_client(connect=(endpoint,))
