"""The drive-model follows the RCX's samples only while it accounts a lost steerer's coast, over a
real zenoh session: no subscriber matches `rcx/sensors` while a figure runs, one appears when the
steerer's token goes, the coast from the last odometry's counts is taken into the pose, and the
subscriber goes again. The test plays the steerer and the RCX; the drive-model is the service."""

from __future__ import annotations

import asyncio
import contextlib
from collections.abc import AsyncIterator
from typing import Any

import pytest
import zenoh

from lejon_bus.bridge import Bus
from lejon_bus.codec import encode
from lejon_bus.keys import Keys
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.common import Pose, WheelPair
from schemas.drive import Accepted, DriveState, MotionEvent, MotionReport, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import SensorSample
from schemas.steer import SteerCommand, SteerMove, SteerOdometry, SteerSetup
from services.drive_model.service import DriveModelService

DIDI = load_profile("didi")  # its sensors count backward
TIMEOUT_S = 10.0
EPOCH = 7


@contextlib.asynccontextmanager
async def matching(
    session: zenoh.Session, key: str
) -> AsyncIterator[tuple[zenoh.Publisher, asyncio.Queue[bool]]]:
    """A publisher on `key` and the changes of whether any subscriber matches it."""
    loop = asyncio.get_running_loop()
    changes: asyncio.Queue[bool] = asyncio.Queue()
    publisher = session.declare_publisher(key)
    listener = publisher.declare_matching_listener(
        lambda status: loop.call_soon_threadsafe(changes.put_nowait, status.matching)
    )
    try:
        yield publisher, changes
    finally:
        listener.undeclare()  # type: ignore[no-untyped-call]
        publisher.undeclare()  # type: ignore[no-untyped-call]


async def until(changes: asyncio.Queue[bool], wanted: bool) -> None:
    async with asyncio.timeout(TIMEOUT_S):
        while await changes.get() is not wanted:
            pass


@pytest.mark.asyncio
async def test_the_drive_model_follows_the_samples_only_to_account_a_lost_steerers_coast(
    endpoint_factory: Any,
) -> None:
    keys = Keys("coast")
    endpoint = endpoint_factory()
    client = BusOptions.for_client(connect=(endpoint,))
    async with Bus(BusOptions.for_daemon(listen=(endpoint,))) as daemon:
        service = DriveModelService(daemon, keys, DIDI)
        service.start()
        async with Bus(client) as rcx, Bus(client) as steerer:
            commands = rcx.subscribe(keys.steer_command, SteerCommand)
            reports = rcx.subscribe(keys.report, MotionReport)
            failed = rcx.subscribe(keys.event("failed"), MotionEvent)
            rcx.declare_token(keys.alive("rcx-sim"))
            steerer.declare_token(keys.alive("steerer"))
            async with matching(rcx.session, keys.sensors) as (samples, changes):
                reply = await rcx.query(
                    keys.submit, SubmitPath([Translate(100.0)], "lost"), SubmitReply, timeout=5
                )
                assert isinstance(reply, Accepted)
                assert isinstance(await commands.get(TIMEOUT_S), SteerSetup)  # sent once both are alive
                assert isinstance(await commands.get(TIMEOUT_S), SteerMove)
                odometry = SteerOdometry(
                    5, "lost", 0, 5, Pose(10.0), WheelPair(12, 12), 0.0, WheelPair(-30, -30), EPOCH
                )
                steerer.publish(keys.steer_odometry, odometry)
                assert (await reports.get(TIMEOUT_S)).time_base == 5
                assert not service.following_samples
                assert not samples.matching_status.matching  # nobody takes the samples while it runs
                await steerer.close()  # the steerer's token goes: lost mid-figure
                assert "steerer not alive" in (await failed.get(TIMEOUT_S)).reason
                await until(changes, True)
                assert service.following_samples
                for seq, count in enumerate((-36, -39, -39, -39, -39), start=6):  # drove 6, coasted 3
                    samples.put(encode(SensorSample(seq, seq * 100.0, count, count, epoch=EPOCH)))
                await until(changes, False)  # accounted: the subscription is undeclared
                assert not service.following_samples
            state = await rcx.query(keys.state, None, DriveState, timeout=5)
        await service.shutdown("test ends")
    assert not state.pose_uncertain and state.pose_uncertainty_cm == 0.0
    assert state.pose.x_cm == pytest.approx(10.0 + 9 / Constants.of(DIDI).tpc)  # 9 ticks on
    assert state.pose.y_cm == pytest.approx(0.0) and state.pose.theta_deg == pytest.approx(0.0)
