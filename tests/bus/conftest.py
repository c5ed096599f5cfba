"""Real zenoh sessions on loopback, on free ports (never 7447): a daemon-role peer and a client."""

from __future__ import annotations

import logging
from collections.abc import AsyncIterator

import pytest
import pytest_asyncio

from lejon_bus.bridge import Bus
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions


@pytest.fixture
def endpoint() -> str:
    return free_endpoint()


@pytest_asyncio.fixture
async def daemon_bus(endpoint: str) -> AsyncIterator[Bus]:
    bus = await Bus.open(BusOptions.for_daemon(listen=(endpoint,)))
    try:
        yield bus
    finally:
        await bus.close()


@pytest_asyncio.fixture
async def client_bus(daemon_bus: Bus, endpoint: str) -> AsyncIterator[Bus]:
    bus = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    try:
        yield bus
    finally:
        await bus.close()


@pytest.fixture(autouse=True)
def _bus_logging(caplog: pytest.LogCaptureFixture) -> None:
    caplog.set_level(logging.INFO, logger="lejon")
