"""What the recording tests share (imported as `recorded`: pytest puts this folder on the path):
a daemon on a free port, a run driven on it, and the same run recorded by a Recorder on a
session of its own."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator, Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

from lejon_bus.bridge import Bus, Raw
from lejon_bus.keys import Delivery, Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.drive import TERMINAL_EVENTS, MotionEvent, SubmitPath, SubmitReply
from schemas.figures import Figure
from services.daemon import RobotOptions, running_fleet
from services.recording.read import Recorded
from services.recording.recorder import Recorder
from services.recording.writer import RecordingWriter


@dataclass
class Run:
    seen: list[tuple[str, bytes]] = field(default_factory=list)
    """(key, payload) as a plain subscriber received them."""
    dropped: int = 0
    ends: dict[str, list[MotionEvent]] = field(default_factory=dict)
    """Each robot's terminal events."""


async def _ready(bus: Bus, keys: Keys, timeout: float = 15.0) -> None:
    wanted = {keys.alive(s) for s in ("drive-model", "steerer", "rcx-sim")}
    async with asyncio.timeout(timeout):
        while await bus.alive(keys.alive_all) != wanted:
            await asyncio.sleep(0.02)


@contextlib.asynccontextmanager
async def daemon(robots: Sequence[str], mode: str = "lockstep", seed: int = 0) -> AsyncIterator[str]:
    """The three services of each robot in this process, on a free loopback endpoint."""
    endpoint = free_endpoint()
    options = RobotOptions(mode=mode)  # type: ignore[arg-type]
    async with running_fleet(robots, options, seed, BusOptions.for_daemon(listen=(endpoint,))):
        yield endpoint


async def drive(
    endpoint: str, robots: Sequence[str], path: Sequence[Figure], run: Run, timeout: float = 60.0
) -> None:
    """Each robot drives `path` (submitted by a client session); `run.seen` is every message a raw
    subscriber on `lejon/<robot>/**` received, until each robot's last figure ended."""
    async with Bus(BusOptions.for_client(connect=(endpoint,))) as client:
        subs = [client.subscribe_raw(Keys(r).all, Delivery.RELIABLE, 1 << 20) for r in robots]
        events = [client.subscribe(Keys(r).events, MotionEvent) for r in robots]
        for robot in robots:
            await _ready(client, Keys(robot))
        for robot in robots:
            await client.query(Keys(robot).submit, SubmitPath(list(path)), SubmitReply, timeout=5.0)
        async with asyncio.timeout(timeout):
            for robot, stream in zip(robots, events, strict=True):
                ends = run.ends.setdefault(robot, [])
                while len(ends) < len(path):
                    event = await stream.get(timeout)
                    if event.kind in TERMINAL_EVENTS:
                        ends.append(event)
        await asyncio.sleep(0.1)  # the last reports after the finished event
        for sub in subs:
            while (raw := sub.get_nowait()) is not None:
                run.seen.append((raw.key, raw.payload))
            run.dropped += sub.dropped


@contextlib.asynccontextmanager
async def recording(endpoint: str, robots: Sequence[str], out: Path) -> AsyncIterator[Recorder]:
    """A Recorder on a session of its own, recording while the body runs; on leaving it has taken
    every message of `Run.seen` (waited for) and the file is finished."""
    async with (
        Bus(BusOptions.for_client(connect=(endpoint,))) as bus,
        Recorder(bus, robots, KeptWriter(out)) as recorder,
    ):
        for robot in robots:  # a query answered: the subscriptions declared before it are known
            await _ready(bus, Keys(robot))
        task = asyncio.ensure_future(recorder.run())
        try:
            yield recorder
        finally:
            task.cancel()
            await asyncio.gather(task, return_exceptions=True)


def raw_pairs(raws: Sequence[Raw]) -> list[tuple[str, bytes]]:
    return [(r.key, r.payload) for r in raws]


def per_key(pairs: Sequence[tuple[str, bytes]]) -> dict[str, list[bytes]]:
    """Each key's payloads in the order they came. Zenoh keeps the order of each key (one
    publisher); across keys a daemon's two putting threads (its loop, the events' fan-out thread)
    may interleave differently on each subscriber's link, so two subscribers agree key by key."""
    keyed: dict[str, list[bytes]] = {}
    for key, payload in pairs:
        keyed.setdefault(key, []).append(payload)
    return keyed


def after_the_start(pairs: Sequence[tuple[str, bytes]]) -> list[tuple[str, bytes]]:
    """(key, payload) without the RCX's `started` event: it comes as the daemon starts, so the
    recorder, which joins first, takes it when a loaded host published it late, the subscriber of
    `drive` (it joins after the recorder is ready) hardly ever. Everything after, both take."""
    return [(k, p) for k, p in pairs if not (k.endswith("/rcx/event") and b'"kind":"started"' in p)]


def held_past_setups(messages: Sequence[Recorded], suffixes: tuple[str, ...]) -> list[Recorded]:
    """`messages` with those whose key ends in one of `suffixes` held back past the next leg's
    set-up: the order a recorder under load may take the drive-model's events and reports in."""
    late: list[Recorded] = []
    held: list[Recorded] = []
    for m in messages:
        if m.key.endswith(suffixes):
            held.append(m)
            continue
        late.append(m)
        if m.key.endswith("steer/command") and b'"type":"setup"' in m.payload:
            late, held = [*late, *held], []
    return [*late, *held]


class KeptWriter(RecordingWriter):
    """A RecordingWriter that also keeps every payload it wrote, per key: a wait can then ask
    whether a payload was written at any moment, before the wait began too."""

    def __init__(self, out: Path) -> None:
        super().__init__(out)
        self.written: dict[str, set[bytes]] = {}

    def add(self, key: str, payload: bytes, log_time_ns: int) -> bool:
        added = super().add(key, payload, log_time_ns)
        if added:
            self.written.setdefault(key, set()).add(payload)
        return added


def caught_up(seen: Sequence[tuple[str, bytes]]) -> Callable[[RecordingWriter], bool]:
    """A `Recorder.until` predicate: the recorder (a KeptWriter) has written each key's last payload
    of `seen`, at any moment. Not "its last payload is that one": a robot in real time goes on
    publishing, and under load the recorder may be past it before the wait begins."""
    last = dict(seen)

    def done(writer: RecordingWriter) -> bool:
        assert isinstance(writer, KeptWriter)
        return all(payload in writer.written.get(key, ()) for key, payload in last.items())

    return done
