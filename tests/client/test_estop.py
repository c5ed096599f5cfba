"""E-stop endpoints over zenoh (a realtime daemon, DIDI's 100 ms time base): a press stops the
motors through the steerer and the RCX, not the drive-model's queue, also with no drive-model at
all; a silent endpoint stops it too; motion is refused until that endpoint releases it and a client
resumes, never by itself; `lejon estop` is an endpoint that stops on its own exit."""

from __future__ import annotations

import asyncio
import os
import sys
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
import pytest_asyncio

from lejon_bus.bridge import Bus, Subscription
from lejon_bus.client import LejonClient, Refused
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.estop import EStopCheckIn, EStopEvent
from schemas.figures import Translate
from schemas.rcx import MotorCommand
from services.daemon import running_services

WAIT_S = 20.0
K = Keys("didi")
FAR = Translate(20000.0)
ROOT = Path(__file__).resolve().parents[2]


@pytest_asyncio.fixture
async def realtime(endpoint: str) -> AsyncIterator[BusOptions]:
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with running_services("didi", "didi", mode="realtime", seed=7, bus=options):
        yield BusOptions.for_client(connect=(endpoint,))


async def stopped_by_both(events: Subscription[EStopEvent]) -> dict[str, EStopEvent]:
    """The `stopped` event of the steerer and of the RCX."""
    seen: dict[str, EStopEvent] = {}
    async with asyncio.timeout(WAIT_S):
        while len(seen) < 2:
            event = await events.get(WAIT_S)
            if event.kind == "stopped":
                seen[event.service] = event
    return seen


async def braked(motors: Subscription[MotorCommand]) -> MotorCommand:
    async with asyncio.timeout(WAIT_S):
        while True:
            command = await motors.get(WAIT_S)
            if all(m.mode == "stop" for m in command.motors):
                return command


async def until_state(client: LejonClient, state: str) -> None:
    async with asyncio.timeout(WAIT_S):
        while (await client.state()).state != state:
            await asyncio.sleep(0.05)


async def until_held_by(client: LejonClient, holders: list[str]) -> None:
    """The drive-model's view of the e-stop: it takes the check-ins on its own subscription, so
    it may come a moment after the steerer's and the RCX's events (it sends none of its own)."""
    async with asyncio.timeout(WAIT_S):
        while (await client.state()).estop != holders:
            await asyncio.sleep(0.05)


@pytest.mark.asyncio
async def test_a_press_stops_the_figure_and_only_release_and_resume_move_it_again(
    realtime: BusOptions,
) -> None:
    async with (
        LejonClient("didi", realtime, client="alice") as alice,
        LejonClient("didi", realtime, client="panel") as panel,
    ):
        estop_events = alice.estop_events()
        far = await alice.submit([FAR], "far")
        await until_state(alice, "MOVING")
        async with panel.estop(timeout_s=1.0) as stop:
            motors: Subscription[MotorCommand] = alice.bus.subscribe(K.motors, MotorCommand)
            stop.press()
            seen = await stopped_by_both(estop_events)
            assert set(seen) == {"steerer", "rcx"}
            assert all(e.stopped_by == ["panel"] and "panel pressed" in e.reason for e in seen.values())
            await braked(motors)
            await until_state(alice, "PAUSED")
            state = await alice.state()
            assert state.stopped and state.estop == ["panel"]
            paused = [e for e in far.events if e.kind == "paused"]
            assert paused and paused[0].reason == "e-stop: panel pressed the e-stop"

            with pytest.raises(Refused) as refused:  # move while stopped
                await alice.resume()
            assert refused.value.field == "estop"
            assert refused.value.rule.startswith("the e-stop is held by panel: release it there")
            queued = await alice.submit([Translate(10.0)], "later")
            assert (await alice.status("later")).status == "queued"

            stop.release()
            async with asyncio.timeout(WAIT_S):
                while (await alice.state()).estop:
                    await asyncio.sleep(0.05)
            state = await alice.state()
            assert state.stopped and state.state == "PAUSED"  # released, but never moving by itself
            assert (await alice.resume()).state == "MOVING"
            assert not (await alice.state()).stopped
            resumed = await asyncio.wait_for(_drain_until(estop_events, "resumed"), WAIT_S)
            assert {e.service for e in resumed} == {"steerer", "rcx"}
            await alice.cancel("far")
            assert [e.kind for e in await queued.finished(WAIT_S)] == ["finished"]
            stop.stop_on_exit = False


async def _drain_until(events: Subscription[EStopEvent], kind: str) -> list[EStopEvent]:
    out = []
    while True:
        event = await events.get(WAIT_S)
        if event.kind == kind:
            out.append(event)
            if {e.service for e in out} >= {"steerer", "rcx"}:
                return out


@pytest.mark.asyncio
async def test_the_stop_works_without_a_drive_model(endpoint: str) -> None:
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with (
        running_services("didi", "didi", services="steerer,rcx-sim", mode="realtime", bus=options),
        await Bus.open(BusOptions.for_client(connect=(endpoint,))) as bus,
    ):
        events: Subscription[EStopEvent] = bus.subscribe(K.estop_events, EStopEvent)
        motors: Subscription[MotorCommand] = bus.subscribe(K.motors, MotorCommand)
        await motors.get(WAIT_S)  # the steerer answers the RCX: both are up and subscribed
        bus.publish(K.estop_endpoint("panel"), EStopCheckIn("panel", 1.0, pressed=True))
        seen = await stopped_by_both(events)
        assert set(seen) == {"steerer", "rcx"}
        command = await braked(motors)
        assert command.seq >= seen["steerer"].seq


@pytest.mark.asyncio
async def test_a_silent_endpoint_stops_the_robot_until_it_checks_in_released(realtime: BusOptions) -> None:
    async with LejonClient("didi", realtime, client="alice") as alice:
        events = alice.estop_events()
        alice.bus.publish(K.estop_endpoint("laptop"), EStopCheckIn("laptop", 0.3))  # and then silence
        seen = await stopped_by_both(events)
        assert all("laptop did not check in within its timeout" in e.reason for e in seen.values())
        handle = await alice.submit([Translate(10.0)], "while-stopped")
        with pytest.raises(Refused, match="held by laptop"):
            await alice.resume()
        assert (await alice.status("while-stopped")).status == "queued"  # the queue holds
        alice.bus.publish(K.estop_endpoint("laptop"), EStopCheckIn("laptop", 5.0, leave=True))
        async with asyncio.timeout(WAIT_S):
            while (await alice.state()).estop:
                await asyncio.sleep(0.05)
        assert (await alice.status("while-stopped")).status == "queued"  # not by itself
        await alice.resume()
        assert [e.kind for e in await handle.finished(WAIT_S)] == ["finished"]


@pytest.mark.asyncio
async def test_lejon_estop_stops_on_a_key_and_on_its_own_exit(realtime: BusOptions) -> None:
    async with LejonClient("didi", realtime, client="alice") as alice:
        events = alice.estop_events()
        env = {**os.environ, "PYTHONPATH": str(ROOT)}
        terminal = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "services.cli.main", "estop", "--as", "desk", "--check-in", "2",
            "--connect", realtime.connect[0],
            stdin=asyncio.subprocess.PIPE, stdout=asyncio.subprocess.PIPE, env=env,
        )  # fmt: skip
        assert terminal.stdin is not None and terminal.stdout is not None
        try:
            first = await asyncio.wait_for(terminal.stdout.readline(), WAIT_S)
            assert first.startswith(b"e-stop   desk is an endpoint of didi")
            terminal.stdin.write(b"stop\n")
            await terminal.stdin.drain()
            seen = await stopped_by_both(events)
            assert all(e.stopped_by == ["desk"] for e in seen.values())
            terminal.stdin.write(b"release\n")
            await terminal.stdin.drain()
            await _drain_released(events)
            await alice.resume()
            assert not (await alice.state()).stopped
            terminal.stdin.close()  # the terminal's own exit: it presses and leaves
            assert await asyncio.wait_for(terminal.wait(), WAIT_S) == 0
        finally:
            if terminal.returncode is None:
                terminal.kill()
                await terminal.wait()
        seen = await stopped_by_both(events)
        assert all("desk pressed the e-stop and left" in e.reason for e in seen.values())
        await until_held_by(alice, [])  # it left: a resume is enough now
        assert (await alice.state()).stopped
        await alice.resume()
        assert not (await alice.state()).stopped


async def _drain_released(events: Subscription[EStopEvent]) -> None:
    seen: set[str] = set()
    async with asyncio.timeout(WAIT_S):
        while seen != {"steerer", "rcx"}:
            event = await events.get(WAIT_S)
            if event.kind == "released":
                seen.add(event.service)


@pytest.mark.asyncio
async def test_a_check_in_on_another_clients_key_is_dropped(realtime: BusOptions) -> None:
    """bob presses as alice on his own key: dropped; his own press after it stops the robot, and
    names bob alone (the station of a page's tab goes beside his name)."""
    async with LejonClient("didi", realtime, client="alice") as alice:
        events = alice.estop_events()
        alice.bus.publish(K.estop_endpoint("bob"), EStopCheckIn("alice", 1.0, pressed=True))
        alice.bus.publish(K.estop_endpoint("bob"), EStopCheckIn("bob", 1.0, pressed=True, station="tab-1"))
        seen = await stopped_by_both(events)
        assert all(e.stopped_by == ["bob/tab-1"] for e in seen.values())
        await until_held_by(alice, ["bob/tab-1"])
