"""A TCP fault proxy between zenoh nodes, for a kernel without netem: asyncio, loopback only.

`FaultProxy(upstream)` listens on a free loopback port and forwards every connection to
`upstream` (a router's `tcp/127.0.0.1:PORT`); a node given `proxy.endpoint` to connect to then
talks to the router through it. The faults, changed at any time (`proxy.link`), act on the bytes
in both directions:

- `delay_s` and `jitter_s`: every chunk is delivered `delay_s` + uniform(0, `jitter_s`) after it
  was read, in order (TCP's: a later chunk never overtakes an earlier one);
- `bandwidth_bps`: bytes per second, each way (a token bucket of one chunk);
- `drop()`: loss as TCP shows it, by dropping every connection at once (zenoh reconnects);
  `loss_per_s`: drops at random instants, that many per second on average;
- `cut(seconds)`: a pulled cable: nothing flows for `seconds`, the connections stay open
  (`silent=True`, what a lease must notice) or are dropped and refused (`silent=False`).

The random faults draw from `random.Random(seed)`. Nothing leaves loopback.
"""

from __future__ import annotations

import asyncio
import contextlib
import random
import socket
import struct
from collections.abc import AsyncIterator
from dataclasses import dataclass, field

CHUNK = 65536


@dataclass
class Link:
    """The faults of the proxied link (both directions), changed freely while it runs."""

    delay_s: float = 0.0
    jitter_s: float = 0.0
    bandwidth_bps: float | None = None
    loss_per_s: float = 0.0


@dataclass
class Counters:
    connections: int = 0
    drops: int = 0
    bytes_up: int = 0
    bytes_down: int = 0
    refused: int = 0


@dataclass(eq=False)
class _Pipe:
    reader: asyncio.StreamReader
    writer: asyncio.StreamWriter
    tasks: list[asyncio.Task[None]] = field(default_factory=list)


class FaultProxy:
    def __init__(self, upstream: str, link: Link | None = None, seed: int = 0) -> None:
        host, port = upstream.removeprefix("tcp/").rsplit(":", 1)
        self.upstream = (host, int(port))
        self.link = link or Link()
        self.counters = Counters()
        self._random = random.Random(seed)
        self._server: asyncio.Server | None = None
        self._connections: set[tuple[_Pipe, _Pipe]] = set()
        self._open = asyncio.Event()
        self._open.set()
        self._refusing = False
        self._loss_task: asyncio.Task[None] | None = None
        self.port = 0

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    async def start(self) -> FaultProxy:
        with socket.socket() as s:  # a free port, then listen on it (loopback only)
            s.bind(("127.0.0.1", 0))
            self.port = s.getsockname()[1]
        self._server = await asyncio.start_server(self._accept, "127.0.0.1", self.port)
        self._loss_task = asyncio.create_task(self._random_loss(), name="faultproxy loss")
        return self

    async def close(self) -> None:
        if self._loss_task is not None:
            self._loss_task.cancel()
        if self._server is not None:
            self._server.close()
        self.drop(count=False)
        if self._server is not None:
            with contextlib.suppress(Exception):
                await asyncio.wait_for(self._server.wait_closed(), 2.0)

    # -- faults ---------------------------------------------------------------------------------------

    def drop(self, count: bool = True) -> int:
        """Drop every connection now (RST-like: both sockets closed); returns how many."""
        dropped = 0
        for pair in list(self._connections):
            self._close(pair)
            dropped += 1
        if count:
            self.counters.drops += dropped
        return dropped

    async def cut(self, seconds: float, silent: bool = True) -> None:
        """Nothing flows for `seconds`: the connections stay open and stall (`silent`), or are
        dropped and every new one refused until the end."""
        self._open.clear()
        if not silent:
            self._refusing = True
            self.drop()
        try:
            await asyncio.sleep(seconds)
        finally:
            self._refusing = False
            self._open.set()

    @contextlib.asynccontextmanager
    async def faults(self, link: Link) -> AsyncIterator[None]:
        """`link` for the block, the previous one after it."""
        before, self.link = self.link, link
        try:
            yield
        finally:
            self.link = before

    # -- forwarding -----------------------------------------------------------------------------------

    async def _accept(self, reader: asyncio.StreamReader, writer: asyncio.StreamWriter) -> None:
        if self._refusing:
            self.counters.refused += 1
            writer.close()
            return
        try:
            up_reader, up_writer = await asyncio.open_connection(*self.upstream)
        except OSError:
            writer.close()
            return
        self.counters.connections += 1
        client, server = _Pipe(reader, writer), _Pipe(up_reader, up_writer)
        pair = (client, server)
        self._connections.add(pair)
        client.tasks.append(asyncio.create_task(self._pump(client, server, pair, up=True)))
        server.tasks.append(asyncio.create_task(self._pump(server, client, pair, up=False)))

    async def _pump(self, source: _Pipe, sink: _Pipe, pair: tuple[_Pipe, _Pipe], up: bool) -> None:
        """Read, hold for the delay, pace for the bandwidth, write: in order, one chunk at a time."""
        queue: asyncio.Queue[tuple[float, bytes] | None] = asyncio.Queue()
        loop = asyncio.get_running_loop()
        writer = asyncio.create_task(self._deliver(queue, sink, pair, up))
        source.tasks.append(writer)
        last_due = 0.0
        try:
            while True:
                data = await source.reader.read(CHUNK)
                if not data:
                    break
                link = self.link
                due = (
                    loop.time()
                    + link.delay_s
                    + (self._random.uniform(0, link.jitter_s) if link.jitter_s else 0)
                )
                last_due = max(last_due, due)  # never overtake an earlier chunk
                queue.put_nowait((last_due, data))
        except (ConnectionError, OSError):
            pass
        finally:
            queue.put_nowait(None)
            if pair in self._connections:  # an end of stream: what was read still goes out
                with contextlib.suppress(asyncio.CancelledError, Exception):
                    await writer
            writer.cancel()
            self._close(pair)

    async def _deliver(
        self,
        queue: asyncio.Queue[tuple[float, bytes] | None],
        sink: _Pipe,
        pair: tuple[_Pipe, _Pipe],
        up: bool,
    ) -> None:
        loop = asyncio.get_running_loop()
        while (item := await queue.get()) is not None:
            due, data = item
            await self._open.wait()  # a silent cut: everything waits here
            if (wait := due - loop.time()) > 0:
                await asyncio.sleep(wait)
            if (bps := self.link.bandwidth_bps) is not None and bps > 0:
                await asyncio.sleep(len(data) / bps)
            await self._open.wait()
            if pair not in self._connections:
                return
            try:
                sink.writer.write(data)
                await sink.writer.drain()
            except (ConnectionError, OSError):
                self._close(pair)
                return
            if up:
                self.counters.bytes_up += len(data)
            else:
                self.counters.bytes_down += len(data)

    def _close(self, pair: tuple[_Pipe, _Pipe]) -> None:
        if pair not in self._connections:
            return
        self._connections.discard(pair)
        for pipe in pair:
            with contextlib.suppress(Exception):
                sock = pipe.writer.get_extra_info("socket")
                if sock is not None:  # no FIN handshake: as a link that died
                    sock.setsockopt(socket.SOL_SOCKET, socket.SO_LINGER, struct.pack("ii", 1, 0))
                pipe.writer.close()
        current = asyncio.current_task()
        for pipe in pair:
            for task in pipe.tasks:
                if task is not current:
                    task.cancel()

    async def _random_loss(self) -> None:
        """Drop the connections at random instants, `loss_per_s` on average (Poisson)."""
        while True:
            rate = self.link.loss_per_s
            if rate <= 0:
                await asyncio.sleep(0.05)
                continue
            await asyncio.sleep(self._random.expovariate(rate))
            if self.link.loss_per_s > 0:
                self.drop()


@contextlib.asynccontextmanager
async def fault_proxy(upstream: str, link: Link | None = None, seed: int = 0) -> AsyncIterator[FaultProxy]:
    proxy = await FaultProxy(upstream, link, seed).start()
    try:
        yield proxy
    finally:
        await proxy.close()
