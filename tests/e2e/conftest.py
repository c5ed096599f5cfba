"""End-to-end rigs: the services on real zenoh sessions over loopback, on free ports (never 7447).

A `Rig` is a client-mode session connected to a daemon, either in this process (`running_services`)
or as `lejon run` subprocesses. It captures every message published under `lejon/<robot>/**` and
every query and reply it makes itself; at the end of each test every captured message must
validate against its key's exported JSON Schema (except what a test injected on purpose).
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import os
import signal
import subprocess
import sys
from collections.abc import AsyncIterator, Awaitable, Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pytest
from schema_validators import validator

from lejon_bus.bridge import Bus, Raw, Subscription
from lejon_bus.codec import decode, encode
from lejon_bus.keys import SERVICES, Keys, spec_of
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.drive import (
    TERMINAL_EVENTS,
    ControlReply,
    ControlRequest,
    DriveState,
    MotionEvent,
    MotionReport,
    SubmitPath,
    SubmitReply,
)
from schemas.figures import Figure
from schemas.rcx import RcxEvent, TruthPose
from services.daemon import Running, running_services

ROOT = Path(__file__).resolve().parents[2]


@dataclass
class Capture:
    """Every message seen on the bus (published or asked/answered by the rig), to validate."""

    messages: list[tuple[str, str, bytes]] = field(default_factory=list)
    """(key, schema stem, payload)."""
    injected: set[bytes] = field(default_factory=set)
    """Payloads a test sent on purpose to be refused; not validated."""
    published: int = 0
    """Messages taken from the subscription (`add_published`)."""

    def add(self, key: str, stem: str, payload: bytes) -> None:
        if payload not in self.injected:
            self.messages.append((key, stem, payload))

    def add_published(self, raw: Raw) -> None:
        self.published += 1
        spec = spec_of(raw.key)
        assert spec is not None, f"message on a key outside the key space: {raw.key}"
        assert raw.encoding == "application/json", (raw.key, raw.encoding)
        self.add(raw.key, spec.schema, raw.payload)

    def validate(self) -> int:
        for key, stem, payload in self.messages:
            errors = list(validator(stem).iter_errors(json.loads(payload)))
            assert not errors, f"{key}: {payload!r} does not validate against {stem}: {errors[0].message}"
        return len(self.messages)


@dataclass
class Rig:
    client: Bus
    keys: Keys
    capture: Capture
    events: Subscription[MotionEvent]
    reports: Subscription[MotionReport]
    truth: Subscription[TruthPose]
    rcx_events: Subscription[RcxEvent]
    running: Running | None = None
    endpoint: str = ""
    seen: list[MotionEvent] = field(default_factory=list)

    async def ask(self, key: str, request: Any, reply_type: Any, timeout: float = 5.0) -> Any:
        spec = spec_of(key)
        assert spec is not None
        payload = None if request is None else (request if isinstance(request, bytes) else encode(request))
        if payload is not None and spec.schema:
            self.capture.add(key, spec.schema, payload)
        raw = await self.client.query_raw(key, payload, timeout=timeout)
        self.capture.add(key, spec.reply_schema, raw)
        return decode(raw, reply_type)

    async def submit(self, figures: Sequence[Figure], command_id: str | None = None) -> SubmitReply:
        reply: SubmitReply = await self.ask(
            self.keys.submit, SubmitPath(list(figures), command_id), SubmitReply
        )
        return reply

    async def submit_raw(self, payload: bytes) -> SubmitReply:
        self.capture.injected.add(payload)
        reply: SubmitReply = await self.ask(self.keys.submit, payload, SubmitReply)
        return reply

    async def control(self, request: ControlRequest | bytes) -> ControlReply:
        if isinstance(request, bytes):
            self.capture.injected.add(request)
        reply: ControlReply = await self.ask(self.keys.control, request, ControlReply)
        return reply

    async def state(self) -> DriveState:
        state: DriveState = await self.ask(self.keys.state, None, DriveState)
        return state

    def inject(self, key: str, payload: bytes) -> None:
        """Publish a message that must be refused (not validated by the capture)."""
        self.capture.injected.add(payload)
        self.client.put_raw(key, payload)

    async def event(self, timeout: float = 10.0) -> MotionEvent:
        event = await self.events.get(timeout)
        self.seen.append(event)
        return event

    async def until(self, kind: str, timeout: float = 10.0) -> MotionEvent:
        """The next event of `kind`, skipping (and keeping in `seen`) the others."""
        async with asyncio.timeout(timeout):
            while (event := await self.event(timeout)).kind != kind:
                pass
        return event

    async def terminals(self, count: int, timeout: float = 20.0) -> list[MotionEvent]:
        out: list[MotionEvent] = []
        async with asyncio.timeout(timeout):
            while len(out) < count:
                event = await self.event(timeout)
                if event.kind in TERMINAL_EVENTS:
                    out.append(event)
        return out

    async def ready(self, services: Sequence[str] = SERVICES, timeout: float = 60.0) -> DriveState:
        """Until the liveliness tokens of `services` are seen, then the drive-model's state. The
        bound is a failure's, not a speed: `lejon run` processes import numpy, numba and zenoh
        before they declare themselves, 12 s for one on a loaded two-core machine."""
        watch = self.client.watch_alive(self.keys.alive_all)
        present: set[str] = set()
        try:
            async with asyncio.timeout(timeout):
                while not set(services) <= present:
                    change = await watch.get(timeout)
                    name = change.key.rsplit("/", 1)[-1]
                    (present.add if change.alive else present.discard)(name)
        finally:
            await watch.close()
        return await self.state()


async def settled(rig: Rig, everything: Subscription[Raw], timeout: float = 5.0) -> None:
    """Until the capture has taken what the daemon published before now: a liveliness round trip
    (its answer comes after what the daemon sent before it, on the same link), then as many
    messages handled as were queued then. A closed daemon answers nothing: the round trip ends on
    its own timeout."""
    async with asyncio.timeout(timeout):
        await rig.client.alive(rig.keys.alive_all, timeout=0.5)
        target = rig.capture.published + everything.pending()
        while rig.capture.published < target:
            await asyncio.sleep(0)  # the capture's task takes and handles the next one


@contextlib.asynccontextmanager
async def client_rig(
    robot: str, endpoint: str, before_validate: Callable[[], Awaitable[Any]] | None = None
) -> AsyncIterator[Rig]:
    """A client-mode rig; `before_validate` runs before the capture is checked (e.g. a shutdown)."""
    keys = Keys(robot)
    client = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    capture = Capture()
    try:
        everything = client.subscribe_raw(keys.all)
        rig = Rig(
            client,
            keys,
            capture,
            client.subscribe(keys.events, MotionEvent),
            client.subscribe(keys.report, MotionReport),
            client.subscribe(keys.truth, TruthPose),
            client.subscribe(keys.rcx_event, RcxEvent),
            endpoint=endpoint,
        )
        client.handle(everything, capture.add_published, "capture")
        yield rig
        await settled(rig, everything)
        if before_validate is not None:
            await before_validate()
            await settled(rig, everything)
        assert capture.validate() > 0
    finally:
        await client.close()


@contextlib.asynccontextmanager
async def in_process_rig(robot: str = "didi", **kwargs: Any) -> AsyncIterator[Rig]:
    """All three services in this process (`running_services`), a client session over TCP."""
    endpoint = free_endpoint()
    stack = contextlib.AsyncExitStack()
    try:
        services = running_services(robot, bus=BusOptions.for_daemon(listen=(endpoint,)), **kwargs)
        running = await stack.enter_async_context(services)
        async with client_rig(robot, endpoint, stack.aclose) as rig:  # the shutdown is captured too
            rig.running = running
            await rig.ready()
            yield rig
    finally:
        await stack.aclose()


class Daemon:
    """`lejon run` subprocesses (spawned, no fork after a session was opened)."""

    def __init__(self) -> None:
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.logs: dict[str, Path] = {}

    def start(self, name: str, log_dir: Path, *args: str) -> subprocess.Popen[bytes]:
        log = log_dir / f"{name}.log"
        self.logs[name] = log
        env = {**os.environ, "PYTHONUNBUFFERED": "1"}
        with log.open("wb") as out:
            proc = subprocess.Popen(
                [sys.executable, "-m", "services.cli.main", "run", *args],
                cwd=ROOT,
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
            )
        self.procs[name] = proc
        return proc

    def log(self, name: str) -> str:
        return self.logs[name].read_text(errors="replace")

    def stop_all(self) -> None:
        for proc in self.procs.values():
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in self.procs.values():
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)


@pytest.fixture
def daemon() -> Any:
    d = Daemon()
    try:
        yield d
    finally:
        d.stop_all()
        for name in d.logs:  # shown by pytest when the test failed
            print(f"----- {name} (exit {d.procs[name].returncode}) -----\n{d.log(name)}")


@pytest.fixture
def in_process() -> Any:
    """`async with in_process(mode="lockstep", seed=3) as rig:` — see `in_process_rig`."""
    return in_process_rig


@pytest.fixture
def client_at() -> Any:
    """`async with client_at(robot, endpoint) as rig:` — a rig for a daemon started elsewhere."""
    return client_rig


@pytest.fixture
def endpoint_factory() -> Any:
    return free_endpoint
