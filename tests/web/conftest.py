"""`lejon web` rigs: the embedded daemon in lockstep on a free loopback port, and the web server
(in the same loop, a client-mode session of its own) on another free port."""

from __future__ import annotations

from collections.abc import AsyncIterator

import pytest
import pytest_asyncio

from lejon_bus.bridge import Bus
from lejon_bus.net import free_port
from lejon_bus.session import BusOptions
from services.daemon import running_services
from services.web.server import WebServer

TOKEN = "s3cret-for-tests"
"""The `guarded_web` server's token (the `token` fixture)."""


@pytest.fixture
def token() -> str:
    return TOKEN


@pytest.fixture
def endpoint() -> str:
    return f"tcp/127.0.0.1:{free_port()}"


@pytest_asyncio.fixture
async def daemon(endpoint: str) -> AsyncIterator[BusOptions]:
    """All three services of DIDI in lockstep (seed 7); yields the client options."""
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with running_services("didi", "didi", mode="lockstep", seed=7, bus=options):
        yield BusOptions.for_client(connect=(endpoint,))


@pytest_asyncio.fixture
async def realtime(endpoint: str) -> AsyncIterator[BusOptions]:
    """The same in realtime (DIDI's 100 ms time base), for what takes seconds of the wall clock."""
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with running_services("didi", "didi", mode="realtime", seed=7, bus=options):
        yield BusOptions.for_client(connect=(endpoint,))


async def start_web(options: BusOptions, token: str | None = None) -> tuple[WebServer, str]:
    bus = await Bus.open(options)
    server = WebServer(bus, None, token=token)
    host, port = await server.start("127.0.0.1", 0)
    return server, f"http://{host}:{port}"


@pytest_asyncio.fixture
async def web(daemon: BusOptions) -> AsyncIterator[str]:
    """`lejon web --all` beside the daemon, without a token; yields its base URL."""
    server, url = await start_web(daemon)
    try:
        yield url
    finally:
        await server.close()
        await server.bus.close()


@pytest_asyncio.fixture
async def guarded_web(daemon: BusOptions) -> AsyncIterator[str]:
    """The same with `--token TOKEN`."""
    server, url = await start_web(daemon, TOKEN)
    try:
        yield url
    finally:
        await server.close()
        await server.bus.close()


@pytest_asyncio.fixture
async def realtime_web(realtime: BusOptions) -> AsyncIterator[str]:
    """`lejon web --all` beside the realtime daemon."""
    server, url = await start_web(realtime)
    try:
        yield url
    finally:
        await server.close()
        await server.bus.close()
