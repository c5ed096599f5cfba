"""A fleet: several robots on one session, each its own keys, tokens and seed, each a lone robot."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from lejon_bus.bridge import Bus
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import SERVICES, Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.drive import Accepted, MotionEvent, SubmitPath, SubmitReply
from schemas.figures import Curve, Figure, Rotate, Translate
from schemas.rcx import TruthPose
from services.daemon import RobotOptions, parse_robots, running_fleet
from services.harness.lockstep import simulate

DIDI = load_profile("didi")
PATH: list[Figure] = [Translate(40.0), Rotate(90.0), Curve(30.0, -60.0, power=5)]
ROBOTS = ("fleet-a", "fleet-b", "fleet-c")
SEED = 20


async def drive(client: Bus, keys: Keys) -> tuple[list[MotionEvent], TruthPose]:
    """Submit PATH to one robot; its finished events and the true pose after the last one."""
    finished = client.subscribe(keys.event("finished"), MotionEvent)
    truth = client.subscribe(keys.truth, TruthPose)
    reply = await client.query(keys.submit, SubmitPath(PATH), SubmitReply, timeout=5.0)
    assert isinstance(reply, Accepted)
    ends = [await finished.get(20.0) for _ in PATH]
    last = ends[-1].seq
    assert last is not None
    while (pose := await truth.get(5.0)).seq < last + 1:
        pass
    return ends, pose


@pytest.mark.asyncio
async def test_that_robot_i_of_a_fleet_in_lockstep_is_the_lone_robot_bit_for_bit(
    endpoint_factory: Any,
) -> None:
    endpoint = endpoint_factory()
    options = RobotOptions("didi", mode="lockstep")
    async with (
        running_fleet(ROBOTS, options, SEED, BusOptions.for_daemon(listen=(endpoint,))) as fleet,
        Bus(BusOptions.for_client(connect=(endpoint,))) as client,
    ):
        async with asyncio.timeout(10.0):
            wanted = {Keys(r).alive(s) for r in ROBOTS for s in SERVICES}
            while await client.alive("lejon/*/alive/*") != wanted:
                await asyncio.sleep(0.02)
        assert [r.keys.robot for r in fleet.robots] == list(ROBOTS)
        results = await asyncio.gather(*(drive(client, Keys(r)) for r in ROBOTS))
    for i, (ends, truth) in enumerate(results):
        alone = simulate(DIDI, PATH, seed=SEED + i)
        assert [e.pose for e in ends] == [f.odometry for f in alone.figures]
        assert truth.pose == alone.truth
    assert results[0][1].pose != results[1][1].pose  # the seeds differ: three different robots


def test_that_a_fleet_list_is_refused_when_empty_repeated_or_invalid() -> None:
    assert parse_robots(" didi-1, didi-2 ") == ("didi-1", "didi-2")
    for bad in ("", "a,,b", "a,a", "a,b/c"):
        with pytest.raises(InvalidInput) as error:
            parse_robots(bad)
        assert error.value.field == "robots"
