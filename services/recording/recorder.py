"""`lejon record` on the bus: every key of some robots (`lejon/<robot>/**`) into a RecordingWriter.

One raw subscription per robot, RELIABLE with a deep queue (`QUEUE_DEPTH`): while the writer keeps
up nothing is dropped, and if it falls behind zenoh's delivery thread waits (backpressure) rather
than losing a sample; `dropped` counts what a queue did drop all the same. The log time of each
message is the wall clock when the loop takes it from the queue (ns since the Unix epoch), the time
a bus receiver sees; the chunk in progress is flushed every `flush_s`, so a SIGKILL loses at most
that much.

Usage::

    async with Recorder(bus, ["didi"], RecordingWriter(path)) as recorder:  # subscribed on entering
        why = await recorder.run(duration_s=60.0, stop=stop_event)  # "duration", "max-bytes", "stopped"
    # left: the subscriptions closed and the file finished (its summary written)
"""

from __future__ import annotations

import asyncio
import importlib.metadata
import time
from collections.abc import Callable, Sequence
from types import TracebackType
from typing import Literal

import msgspec

from lejon_bus.bridge import Bus, Raw, Subscription
from lejon_bus.keys import Delivery, Keys
from lejon_bus.profile import load_profile
from schemas.profile import DriveParameters
from services.recording.writer import RecordingWriter

QUEUE_DEPTH = 65536
FLUSH_S = 1.0
Stopped = Literal["duration", "max-bytes", "stopped"]


def version() -> str:
    """The installed lejon-bus distribution's version ("unknown" when run from a bare checkout)."""
    try:
        return importlib.metadata.version("lejon-bus")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


def describe(writer: RecordingWriter, robots: Sequence[str], profile: DriveParameters, now_ns: int) -> None:
    """The file's metadata `lejon` (robots, version, profile name) and each robot's profile as an
    attachment `profile/<robot>.json` (the daemon does not publish its profile: the recorder is told)."""
    writer.metadata(
        "lejon",
        {
            "robots": ",".join(robots),
            "version": version(),
            "profile": profile.name,
            "recorder": "lejon record",
        },
    )
    data = msgspec.json.encode(profile)
    for robot in robots:
        writer.attach(f"profile/{robot}.json", data, now_ns)


class Recorder:
    def __init__(
        self,
        bus: Bus,
        robots: Sequence[str],
        writer: RecordingWriter,
        clock: Callable[[], int] = time.time_ns,
        flush_s: float = FLUSH_S,
        profile: DriveParameters | None = None,
    ) -> None:
        self._bus = bus
        self.robots = list(robots)
        self.profile = profile or load_profile("didi")
        self.keys = [Keys(robot) for robot in robots]
        self.writer = writer
        self._clock = clock
        self._flush_s = flush_s
        self._subscriptions: list[Subscription[Raw]] = []
        self._full = asyncio.Event()
        self._waiters: list[tuple[Callable[[RecordingWriter], bool], asyncio.Future[None]]] = []
        """`until`'s predicates, each checked after every message written."""
        self.started_ns = 0
        self.stopped_ns = 0

    async def __aenter__(self) -> Recorder:
        describe(self.writer, self.robots, self.profile, self._clock())
        for keys in self.keys:
            self._subscriptions.append(self._bus.subscribe_raw(keys.all, Delivery.RELIABLE, QUEUE_DEPTH))
        self.started_ns = self._clock()
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        try:
            for subscription in self._subscriptions:
                while (raw := subscription.get_nowait()) is not None:  # what arrived before the stop
                    self._write(raw)
                await subscription.close()
        finally:
            self.stopped_ns = self.stopped_ns or self._clock()
            self.writer.finish()

    @property
    def dropped(self) -> int:
        return sum(s.dropped for s in self._subscriptions)

    def _write(self, raw: Raw) -> None:
        if not self.writer.add(raw.key, raw.payload, self._clock()):
            self._full.set()
        for predicate, done in self._waiters:
            if not done.done() and predicate(self.writer):
                done.set_result(None)

    async def _pump(self, subscription: Subscription[Raw]) -> None:
        async for raw in subscription:
            self._write(raw)
            while (more := subscription.get_nowait()) is not None:  # a backlog in one go
                self._write(more)
            if self._full.is_set():
                return

    async def _flush(self) -> None:
        while True:
            await asyncio.sleep(self._flush_s)
            self.writer.flush()

    async def run(self, duration_s: float | None = None, stop: asyncio.Event | None = None) -> Stopped:
        """Record until `duration_s` passes, the writer's size limit is reached or `stop` is set."""
        stop = stop or asyncio.Event()
        tasks = [asyncio.ensure_future(self._pump(s)) for s in self._subscriptions]
        tasks.append(asyncio.ensure_future(self._flush()))
        full = asyncio.ensure_future(self._full.wait())
        stopped = asyncio.ensure_future(stop.wait())
        try:
            done, _ = await asyncio.wait(
                [full, stopped], timeout=duration_s, return_when=asyncio.FIRST_COMPLETED
            )
        finally:
            for task in [*tasks, full, stopped]:
                task.cancel()
            await asyncio.gather(*tasks, full, stopped, return_exceptions=True)
        self.stopped_ns = self._clock()
        if full in done:
            return "max-bytes"
        return "stopped" if stopped in done else "duration"

    async def until(self, predicate: Callable[[RecordingWriter], bool], timeout: float) -> None:
        """Until `predicate(writer)` holds (checked after each message written), TimeoutError after
        `timeout` s: for tests and tools that wait for what they know was published."""
        if predicate(self.writer):
            return
        waiter = (predicate, asyncio.get_running_loop().create_future())
        self._waiters.append(waiter)
        try:
            await asyncio.wait_for(waiter[1], timeout)
        finally:
            self._waiters.remove(waiter)
