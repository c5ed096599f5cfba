"""The RCX's deadman: a stream of motor commands at full power that stops, as when the RCX's link
is cut, brakes the robot on the first time base without a command. Over zenoh, in realtime; the
distance is measured on `rcx/truth` (benchmarks/stop_on_supervisor_loss.py --loss link: 9.6-9.7 cm;
30.6-32.5 cm when the deadman waited 5 time bases)."""

from __future__ import annotations

import asyncio
import math

import pytest

from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.rcx import MotorCommand, MotorOutput, RcxEvent, SensorSample, TruthPose
from services.daemon import running_services

STAND_CM = 15.0
"""Asserted: two time bases at DIDI's top speed (the one whose command came, the one the deadman
brakes) plus the braking; 5 time bases without a command drove about 30 cm."""


@pytest.mark.asyncio
async def test_the_deadman_brakes_on_the_first_time_base_without_a_command() -> None:
    daemon = BusOptions.for_daemon(listen=(free_endpoint(),))  # a free port, never 7447
    async with running_services("dm1", services="rcx-sim", mode="realtime", seed=3, bus=daemon) as running:
        bus, keys = running.bus, running.keys
        truth = bus.subscribe(keys.truth, TruthPose)
        samples = bus.subscribe(keys.sensors, SensorSample)
        events = bus.subscribe(keys.rcx_event, RcxEvent)
        forward = (MotorOutput("forward", 7), MotorOutput("forward", 7))
        answering = True

        async def steer() -> None:
            async for sample in samples:
                if answering:
                    bus.publish(keys.motors, MotorCommand(sample.seq, forward))

        task = asyncio.create_task(steer())
        try:
            before = await truth.get(10.0)
            for _ in range(200):  # until a full time base's travel (4.9 cm) since the pose before
                last = await truth.get(5.0)
                if last.seq == before.seq + 1 and last.pose.x_cm - before.pose.x_cm > 4.5:
                    break
                before = last
            else:
                raise AssertionError("never at full speed")
            answering = False  # the cut: no command reaches the RCX from here
            poses = [await truth.get(5.0) for _ in range(3)]
            while not poses[-1].pose == poses[-2].pose == poses[-3].pose:
                assert len(poses) < 60, "still moving"
                poses.append(await truth.get(5.0))
        finally:
            task.cancel()
        end = poses[-1].pose
        travelled = math.hypot(end.x_cm - last.pose.x_cm, end.y_cm - last.pose.y_cm)
        print(f"commands cut at full speed: {travelled:.1f} cm to the stand")
        assert travelled < STAND_CM
        event = await events.get(5.0)
        while event.kind != "deadman":
            event = await events.get(5.0)
        assert event.reason.startswith("no motor command for 1 time base")
