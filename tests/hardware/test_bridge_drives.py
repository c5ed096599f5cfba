"""Each bridge under the whole navigator (steerer and drive-model above it, over zenoh): the demo
course, and a robot whose motors are mounted the other way round.

The demo course takes about 20 s of real time a run, so it is driven once per device, the NXT on
one of its links: the links themselves are the conformance suite's and the fake brick's tests,
and the simulated RCX drives it in tests/client/test_demo.py."""

from __future__ import annotations

import math
from typing import Any

import pytest

from lejon_bus.client import LejonClient
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from schemas.figures import Translate
from services.harness.course import COURSE


async def last_truth(rig: Any) -> Any:
    truth = await rig.truth.get(3.0)
    while (newer := rig.truth.get_nowait()) is not None:
        truth = newer
    return truth


@pytest.mark.asyncio
async def test_the_bridge_drives_the_demo_course(device_kind: Any, bridge: Any) -> None:
    async with bridge(device_kind, full=True) as rig, LejonClient(rig.keys.robot, bus=rig.client) as client:
        handle = await client.submit(list(COURSE), "course")
        ends = await handle.finished(timeout=90.0)
        assert [e.kind for e in ends] == ["finished"] * len(COURSE)
        truth = await last_truth(rig)
        end = ends[-1].global_pose
        assert end is not None
        # back where it started (the course is closed), in truth and by its own odometry
        assert math.hypot(truth.pose.x_cm, truth.pose.y_cm) < 15.0, truth
        assert math.hypot(end.x_cm - truth.pose.x_cm, end.y_cm - truth.pose.y_cm) < 10.0, (end, truth)


@pytest.mark.asyncio
async def test_reversed_motors_and_sensors_come_from_the_profile(
    kind: Any, bridge: Any, reversed_robot: Any
) -> None:
    """A robot built with its motors the other way round drives forward when its profile says so:
    the bridge passes levels and counts as they are, the steerer turns them."""
    turned = reversed_robot(load_profile(kind.profile))
    async with (
        bridge(kind, turned, turned, full=True) as rig,
        LejonClient(rig.keys.robot, bus=rig.client) as client,
    ):
        handle = await client.submit([Translate(30.0)], "ahead")
        ends = await handle.finished(timeout=30.0)
        assert ends[0].kind == "finished"
        sample = await rig.fresh()
        assert turned.sensors_count_backward
        most = -0.8 * 30.0 * Constants.of(turned).tpc
        assert sample.ticks_left < most and sample.ticks_right < most, sample  # it counted down
        truth = await last_truth(rig)
        assert 27.0 < truth.pose.x_cm < 33.0 and abs(truth.pose.y_cm) < 3.0, truth  # and went forward
