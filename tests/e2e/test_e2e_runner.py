"""The runner on its own: the service list, and a service that dies by itself (lockstep timeout)."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from lejon_bus.bridge import Bus
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.rcx import MotorCommand, MotorOutput, RcxEvent, SensorSample
from services.daemon import parse_services, running_services
from services.drive_model.loss import brake
from services.rcx_sim.service import LockstepTimeout


def test_services_start_in_dependency_order_and_unknown_names_are_refused() -> None:
    assert parse_services("drive-model,steerer,rcx-sim") == ("rcx-sim", "steerer", "drive-model")
    assert parse_services(" steerer ") == ("steerer",)
    for bad in ("", "steerer,pilot", ","):
        with pytest.raises(InvalidInput) as info:
            parse_services(bad)
        assert info.value.field == "services"


@pytest.mark.asyncio
async def test_lockstep_rcx_waits_on_idle_and_fails_loudly_on_a_missing_command(
    endpoint_factory: Any,
) -> None:
    """A hand-played steerer: idle answers are waited on forever, a silence while moving is not."""
    endpoint = endpoint_factory()
    keys = Keys("rt")
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with (
        running_services(
            "rt", services="rcx-sim", mode="lockstep", bus=options, lockstep_timeout_s=0.3
        ) as running,
        Bus(BusOptions.for_client(connect=(endpoint,))) as steerer,
    ):
        samples = steerer.subscribe(keys.sensors, SensorSample)
        events = steerer.subscribe(keys.rcx_event, RcxEvent)
        steerer.declare_token(keys.alive("steerer"))  # the RCX republishes the sample it waits on
        sample = await samples.get(5.0)
        assert sample.seq == 0
        forward = MotorOutput("forward", 7)
        steerer.publish(keys.motors, MotorCommand(0, (forward, forward), idle=True))
        failed = asyncio.ensure_future(running.failed())
        done, _ = await asyncio.wait({failed}, timeout=0.6)  # twice the timeout: idle is not timed
        assert not done and samples.get_nowait() is None
        steerer.publish(keys.motors, MotorCommand(0, (forward, forward)))
        assert (await samples.get(5.0)).seq == 1
        steerer.publish(keys.motors, MotorCommand(1, (forward, forward)))
        second = await samples.get(5.0)
        assert second.seq == 2 and second.ticks_left != 0
        error = await asyncio.wait_for(failed, 5.0)  # no answer to sample 2: fails after 0.3 s
        assert isinstance(error, LockstepTimeout) and "sample 2" in str(error)
        while (event := await events.get(5.0)).kind != "lockstep-timeout":
            pass
        assert event.seq == 2


@pytest.mark.asyncio
async def test_lockstep_rcx_braked_by_the_drive_model_still_fails_loudly(endpoint_factory: Any) -> None:
    """The drive-model's brake when the steerer vanishes mid-figure (`loss.brake`), for the very
    sample the RCX waits on: the RCX brakes a time base on it and, no steerer answering, fails by
    its lockstep timeout (an idle brake made it wait for ever)."""
    endpoint = endpoint_factory()
    keys = Keys("rb")
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with (
        running_services(
            "rb", services="rcx-sim", mode="lockstep", bus=options, lockstep_timeout_s=0.3
        ) as running,
        Bus(BusOptions.for_client(connect=(endpoint,))) as steerer,
    ):
        samples = steerer.subscribe(keys.sensors, SensorSample)
        steerer.declare_token(keys.alive("steerer"))
        assert (await samples.get(5.0)).seq == 0
        forward = MotorOutput("forward", 7)
        steerer.publish(keys.motors, MotorCommand(0, (forward, forward)))  # moving
        assert (await samples.get(5.0)).seq == 1
        failed = asyncio.ensure_future(running.failed())
        steerer.publish(keys.motors, brake(1))  # the drive-model's, for the sample waited on
        assert (await samples.get(5.0)).seq == 2  # stepped: braked for a time base
        error = await asyncio.wait_for(failed, 5.0)
        assert isinstance(error, LockstepTimeout) and "sample 2" in str(error)
