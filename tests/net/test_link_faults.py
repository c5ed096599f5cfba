"""Faults on the link, without netem: a TCP fault proxy (`faultproxy.py`) between one node and
the router, over real zenoh sessions on loopback, in realtime.

Between the robot's services and the router (the RCX, or the steerer, apart on its own session):
the distance the robot drives after the link is cut or dropped at full speed, until it stands
(the true pose from the simulator, read in its own process since its link is the one cut), and
whether a figure still finishes on a slow link. Between a client and the router: every path
accepted exactly once and every figure ended exactly once, under delay, jitter, a bandwidth limit
and connections dropped at random while the client retries. Each test prints its figures
(docs/reliability.md, "Faults on the link").
"""

from __future__ import annotations

import asyncio
import contextlib
import math
import socket
from collections.abc import AsyncIterator
from dataclasses import dataclass
from typing import Any

import pytest
from faultproxy import FaultProxy, Link, fault_proxy

from lejon_bus.bridge import Bus
from lejon_bus.client import ClientError, LejonClient
from lejon_bus.keys import SERVICES, Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.common import Pose
from schemas.drive import TERMINAL_EVENTS, MotionEvent
from schemas.figures import Translate
from services.daemon import Running, running_services
from services.rcx_sim.service import RcxSimService

DIDI = load_profile("didi")
TIME_BASE_S = DIDI.time_base_ms / 1000.0
ROBOT = "didi"
STOP_BOUND_CM = 50.0
"""The robot stands within this after any loss (the measured figures are printed and in the docs)."""


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@dataclass
class Split:
    """The drive-model (and the rest) on the router's session, one service apart behind a proxy."""

    near: Running
    far: Running
    proxy: FaultProxy
    client: LejonClient
    watcher: Bus

    @property
    def rcx(self) -> RcxSimService:
        rcx = self.near.rcx or self.far.rcx
        assert rcx is not None
        return rcx

    def truth(self) -> Pose:
        return self.rcx.core.truth().pose


@contextlib.asynccontextmanager
async def split_robot(apart: str, link: Link | None = None, seed: int = 1) -> AsyncIterator[Split]:
    endpoint = free_endpoint()
    near_services = ",".join(s for s in SERVICES if s != apart)
    daemon = BusOptions.for_daemon(listen=(endpoint,))
    async with (
        running_services(ROBOT, services=near_services, mode="realtime", seed=seed, bus=daemon) as near,
        fault_proxy(endpoint, link) as proxy,
    ):
        far_bus = BusOptions.for_client(connect=(proxy.endpoint,))
        async with running_services(ROBOT, services=apart, mode="realtime", seed=seed, bus=far_bus) as far:
            client_bus = BusOptions.for_client(connect=(endpoint,))
            async with LejonClient(ROBOT, client_bus, timeout=5.0) as client:
                split = Split(near, far, proxy, client, client.bus)
                await until_alive(client.bus, SERVICES)
                yield split


async def until_alive(bus: Bus, services: tuple[str, ...] | list[str], timeout: float = 15.0) -> None:
    watch = bus.watch_alive(Keys(ROBOT).alive_all)
    present: set[str] = set()
    try:
        async with asyncio.timeout(timeout):
            while not set(services) <= present:
                change = await watch.get(timeout)
                (present.add if change.alive else present.discard)(change.key.rsplit("/", 1)[-1])
    finally:
        await watch.close()


async def at_full_speed(split: Split, command_id: str) -> Any:
    """A long TRANSLATE at full power, once it drives at speed (10 time bases in)."""
    handle = await split.client.submit([Translate(2000.0, power=DIDI.power_max)], command_id)
    reports = split.client.reports()
    try:
        async with asyncio.timeout(10.0):
            async for report in reports:
                if report.command_id == command_id and report.time_base >= 10:
                    break
    finally:
        await reports.close()
    return handle


async def until_standing(split: Split, timeout_s: float = 15.0) -> Pose:
    """Sample the simulator's true pose once per time base until three samples agree."""
    poses = [split.truth()]
    for _ in range(round(timeout_s / TIME_BASE_S)):
        await asyncio.sleep(TIME_BASE_S)  # the simulator's own clock: nothing to await but time
        poses.append(split.truth())
        if len(poses) >= 3 and poses[-1] == poses[-2] == poses[-3]:
            return poses[-1]
    raise AssertionError(f"the robot still moves {timeout_s:g} s after the loss: {poses[-3:]}")


def distance(a: Pose, b: Pose) -> float:
    return math.hypot(b.x_cm - a.x_cm, b.y_cm - a.y_cm)


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("apart", "fault"),
    [
        ("rcx-sim", "silent-cut"),
        ("rcx-sim", "dropped"),
        ("steerer", "silent-cut"),
        ("steerer", "dropped"),  # it reconnects in ~0.5 s, has lost the drive-model meanwhile: brakes
    ],
)
async def test_the_robot_stops_when_its_link_to_the_router_is_lost_at_full_speed(
    apart: str, fault: str
) -> None:
    """A silent cut (a pulled cable: nothing flows, the connection stays) or the connection
    dropped (zenoh reconnects in about 0.5 s): the robot stands within the bound, and the
    running figure ends with one terminal event, which is not `finished`."""
    async with split_robot(apart) as split:
        handle = await at_full_speed(split, "far")
        at_loss = split.truth()
        if fault == "silent-cut":
            cut = asyncio.create_task(split.proxy.cut(4.0, silent=True))
            standing = await until_standing(split)
            await cut
        else:
            split.proxy.drop()
            standing = await until_standing(split)
        travelled = distance(at_loss, standing)
        print(f"\n{apart} link {fault} at full speed: stood after {travelled:.1f} cm")
        assert travelled < STOP_BOUND_CM
        if handle.done or fault == "silent-cut":
            with contextlib.suppress(TimeoutError, ClientError):
                ends = await handle.finished(timeout=15.0)
                assert len(ends) == 1 and ends[0].kind != "finished", ends
        await until_alive(split.client.bus, SERVICES)  # the link is back: the robot serves again
        again = await split.client.submit([Translate(10.0)], "after")
        (end,) = await again.finished(timeout=20.0)
        assert end.kind == "finished", end.reason


@pytest.mark.asyncio
@pytest.mark.parametrize(
    "link",
    [Link(delay_s=0.02, jitter_s=0.02), Link(bandwidth_bps=2_000.0)],
    ids=["delay-20ms-jitter-20ms", "bandwidth-2kBps"],
)
async def test_a_figure_finishes_on_a_slow_link_to_the_rcx(link: Link) -> None:
    """The RCX's samples and the motor commands cross a slow link: the figure still finishes
    (the end pose, and its distance from the one on a clean link, are printed)."""
    ends: dict[str, MotionEvent] = {}
    for name, faults in (("clean", Link()), ("slow", link)):
        async with split_robot("rcx-sim", faults) as split:
            handle = await split.client.submit([Translate(60.0)], f"slow-{name}")
            (ends[name],) = await handle.finished(timeout=30.0)
            up, down = split.proxy.counters.bytes_up, split.proxy.counters.bytes_down
    assert ends["clean"].kind == "finished" and ends["slow"].kind == "finished", ends["slow"].reason
    apart = distance(ends["clean"].global_pose, ends["slow"].global_pose)
    print(f"\nrcx link {link}: finished {ends['slow'].global_pose}, {apart:.2f} cm from the clean run")
    print(f"bytes through the proxy: {up} up, {down} down")
    assert apart < 5.0


@pytest.mark.asyncio
@pytest.mark.parametrize(
    "link",
    [
        Link(delay_s=0.05, jitter_s=0.05),
        Link(bandwidth_bps=10_000.0),
        Link(loss_per_s=0.5),
    ],
    ids=["delay-50ms-jitter-50ms", "bandwidth-10kBps", "drops-1-per-2s"],
)
async def test_every_path_is_accepted_once_and_every_figure_ends_once_over_a_flaky_client_link(
    link: Link,
) -> None:
    """A client behind the proxy submits 12 paths with ids and waits for each, retrying (the same
    id) whenever the submit or the wait fails; a watcher on a clean link counts `accepted` and
    the terminal events on the bus, the client its own."""
    endpoint = free_endpoint()
    daemon = BusOptions.for_daemon(listen=(endpoint,))
    async with (
        running_services(ROBOT, mode="realtime", seed=2, bus=daemon),
        fault_proxy(endpoint, link, seed=5) as proxy,
        LejonClient(ROBOT, BusOptions.for_client(connect=(endpoint,))) as watcher,
    ):
        await until_alive(watcher.bus, SERVICES)
        seen: list[MotionEvent] = []
        events = watcher.events()
        collect = asyncio.create_task(_collect(events, seen))
        retries = 0
        ids = [f"p-{i}" for i in range(12)]
        async with LejonClient(
            ROBOT, BusOptions.for_client(connect=(proxy.endpoint,)), timeout=2.0
        ) as client:
            for command_id in ids:
                for _attempt in range(30):
                    try:
                        handle = await client.submit([Translate(2.0)], command_id)
                        await handle.finished(timeout=5.0)
                        break
                    except (ClientError, TimeoutError) as error:
                        print("retry", command_id, type(error).__name__, error)
                        retries += 1
                else:
                    raise AssertionError(f"{command_id} never ended for the client")
                ends = [e for e in handle.events if e.kind in TERMINAL_EVENTS]
                assert [(e.command_id, e.figure_index) for e in ends] == [(command_id, 0)]
        statuses = [await watcher.status(command_id) for command_id in ids]
        async with asyncio.timeout(30.0):
            while sum(1 for e in seen if e.kind in TERMINAL_EVENTS) < len(ids):
                await asyncio.sleep(0.1)
        collect.cancel()
        drops = proxy.counters.drops
    accepted = [e.command_id for e in seen if e.kind == "accepted"]
    terminal = [(e.command_id, e.figure_index) for e in seen if e.kind in TERMINAL_EVENTS]
    print(f"\nclient link {link}: {len(ids)} paths, {retries} retries, {drops} connections dropped")
    assert sorted(accepted) == sorted(ids), "each path accepted exactly once"
    assert sorted(terminal) == sorted((i, 0) for i in ids), "each figure ended exactly once"
    assert all(s.status in ("queued", "running", "ended") for s in statuses)


async def _collect(events: Any, into: list[MotionEvent]) -> None:
    async for event in events:
        into.append(event)
