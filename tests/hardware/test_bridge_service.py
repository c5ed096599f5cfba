"""The bridge's brake on the tick (`BridgeService._stop_on_the_tick`) against a scripted device."""

from __future__ import annotations

import asyncio
import time

import pytest

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.common import WheelPair
from schemas.rcx import MotorCommand, MotorOutput
from services.hardware import service
from services.hardware.contract import DeviceInfo, Reading
from services.hardware.service import BridgeService


class ScriptedDevice:
    """A device that coasts on past its limits and answers each read with the next scripted counts,
    read the moment it is asked; it records every write."""

    limit_brakes = False

    def __init__(self, counts: list[tuple[int, int]]) -> None:
        self.counts = counts
        self.applied: list[tuple[MotorOutput, MotorOutput]] = []

    def open(self, ports: object) -> DeviceInfo:
        raise AssertionError("not opened here")

    def read(self) -> Reading:
        left, right = self.counts.pop(0) if len(self.counts) > 1 else self.counts[0]
        return Reading(left, right, time.monotonic(), time.time() * 1000.0)

    def apply(self, left: MotorOutput, right: MotorOutput, limit: WheelPair, since: Reading) -> None:
        self.applied.append((left, right))

    def keep_alive(self) -> None:
        pass

    def close(self) -> None:
        pass


@pytest.mark.asyncio
async def test_a_read_that_brakes_both_wheels_at_once_ends_the_watch_cleanly(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """The left wheel past its tick on a read, the right one due within the same write: one brake
    for both, and the right wheel, braked by then, is not timed again (the watch ended on an
    exception before). The window for one write is widened to half a second, so that the right
    wheel's own timer cannot come before a read that a loaded host hands back late."""
    monkeypatch.setattr(service, "ONE_WRITE_S", 0.5)
    profile = load_profile("nxt")
    bus = await Bus.open(BusOptions.for_daemon(listen=(free_endpoint(),)))
    device = ScriptedDevice([(60, 60)])
    bridge = BridgeService(bus, Keys("scripted"), profile, device)
    try:
        now = time.monotonic()
        # 600 ticks/s over the last 50 ms; the timings scripted: the left wheel's brake due in a
        # second, the right one's in 250 ms (within the write's window), then 1 ms for what a read
        # leaves; the read finds the left wheel past its 30 ticks and the right one 2 short of its 32
        bridge._readings[1] = Reading(0, 0, now - 0.07, 0.0)
        bridge._readings[2] = Reading(30, 30, now - 0.02, 0.0)
        since = bridge._readings[2]
        bridge._arrival = lambda ticks, output, speed: {30: 1.0, 32: 0.27}.get(ticks, 0.001)  # type: ignore[method-assign]
        go = MotorOutput("forward", 100)
        command = MotorCommand(2, (go, go), stop_after=WheelPair(30, 32))
        bridge._outputs = (command, [go, go], WheelPair(bridge.guard, bridge.guard), since)
        bridge._brake_due = float("inf")
        watch = asyncio.get_running_loop().create_task(bridge._stop_on_the_tick(command, [0, 1], since))
        await asyncio.wait_for(watch, timeout=2.0)
        for _ in range(100):  # the brake's write, on the bridge's worker
            if device.applied:
                break
            await asyncio.sleep(0.01)
        assert device.applied == [(MotorOutput("stop"), MotorOutput("stop"))]
        assert bridge._brake_due == float("inf")
    finally:
        bridge._worker.shutdown(wait=False)
        await bus.close()
