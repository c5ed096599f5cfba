"""The secure router of deploy/zenoh/ (TLS, user/password, access control) with
a throw-away CA made at test time. A TLS operator drives the robot; a plain-text client, a client
without the CA and a wrong password cannot connect; an operator's forged events, reports, truth,
motor commands and liveliness tokens never reach anyone; the CLI tells a refused login apart
from an absent daemon."""

from __future__ import annotations

import asyncio
import shutil
from collections.abc import AsyncIterator
from typing import Any

import pytest
import pytest_asyncio

from lejon_bus.bridge import Bus, NoReply, PresenceChange, Subscription
from lejon_bus.client import LejonClient, LoginRefused
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.common import Pose
from schemas.drive import DriveState, MotionEvent, MotionReport
from schemas.figures import Translate
from schemas.rcx import MotorCommand, MotorOutput, TruthPose
from services.cli.main import main
from services.daemon import running_services

K = Keys("didi")
WAIT_S = 20.0

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl binary")


@pytest_asyncio.fixture
async def buses(site: Any) -> AsyncIterator[tuple[Bus, Bus, Bus]]:
    """(robot, operator a, operator b), each a TLS client of the secure router."""
    router = await Bus.open(site.router)
    opened = [router]
    try:
        users = [
            ("robot", "change-me-robot"),
            ("operator", "change-me-operator"),
            ("operator", "change-me-operator"),
        ]
        for user, password in users:
            opened.append(await Bus.open(site.client(user, password)))
        yield opened[1], opened[2], opened[3]
    finally:
        for bus in reversed(opened):
            await bus.close()


async def settled(asker: Bus, state: DriveState) -> None:
    """Until the robot's queryable is known to the router (declarations travel asynchronously)."""
    for _ in range(50):
        try:
            assert await asker.query(K.state, None, DriveState, timeout=0.3) == state
            return
        except NoReply:
            continue
    raise AssertionError("the operator got no state")


async def round_trip(bus: Bus) -> None:
    """A query through the router: what `bus` sent before it has been handled by the router."""
    await bus.query(K.state, None, DriveState, timeout=5.0)


@pytest.mark.asyncio
async def test_an_operator_asks_and_receives_but_forges_nothing(buses: tuple[Bus, Bus, Bus]) -> None:
    robot, mallory, alice = buses
    state = DriveState("IDLE", None, [], Pose(), Pose())
    robot.serve_empty(K.state, lambda: state)
    events: Subscription[MotionEvent] = alice.subscribe(K.events, MotionEvent)
    reports: Subscription[MotionReport] = alice.subscribe(K.report, MotionReport)
    truth: Subscription[TruthPose] = alice.subscribe(K.truth, TruthPose)
    motors: Subscription[MotorCommand] = robot.subscribe(K.motors, MotorCommand)
    presence: Subscription[PresenceChange] = alice.watch_alive(K.alive_all)
    await settled(alice, state)
    await settled(mallory, state)

    fake = MotionEvent("finished", "alice-1", 0, Pose(150.0), Pose(150.0))
    mallory.publish(K.event("finished"), fake)
    mallory.publish(K.report, MotionReport("alice-1", 0, 1, "MOVING", Pose(150.0), Pose(150.0), 0.0, 0.0))
    mallory.publish(K.truth, TruthPose(1, 100.0, Pose(150.0)))
    float_ = MotorOutput("float")
    mallory.publish(K.motors, MotorCommand(1, (float_, float_)))
    mallory.declare_token(K.alive("steerer"))
    await round_trip(mallory)  # everything above reached the router (one link, in order)

    real = MotionEvent("started", "alice-1", 0, Pose(), Pose())
    robot.publish(K.event("started"), real)
    robot.publish(K.report, MotionReport("alice-1", 0, 1, "MOVING", Pose(1.0), Pose(1.0), 0.0, 0.0))
    robot.publish(K.truth, TruthPose(2, 200.0, Pose(1.0)))
    robot.publish(K.motors, MotorCommand(99, (float_, float_)))
    robot.declare_token(K.alive("rcx-sim"))
    assert await events.get(5.0) == real  # the forged `finished` never arrived
    assert (await reports.get(5.0)).pose == Pose(1.0)
    assert (await truth.get(5.0)).seq == 2
    assert (await motors.get(5.0)).seq == 99
    change = await presence.get(5.0)
    assert change.alive and change.key == K.alive("rcx-sim")  # not mallory's fake steerer
    assert events.pending() == reports.pending() == truth.pending() == 0


@pytest.mark.asyncio
async def test_a_tls_operator_drives_the_robot_and_nobody_else_gets_in(site: Any) -> None:
    async with running_services("didi", "didi", mode="lockstep", seed=5, bus=site.router):
        async with LejonClient("didi", site.client(), timeout=5.0) as operator:
            handle = await operator.submit([Translate(20.0)], "over-tls")
            (end,) = await handle.finished(WAIT_S)
            assert end.kind == "finished" and end.pose.x_cm > 15.0
            assert (await operator.status("over-tls")).status == "ended"
        plain = BusOptions.for_client(connect=(site.endpoint.replace("tls/", "tcp/"),))
        no_ca = site.client(ca=str(site.tls / "router.pem"))  # not the CA that signed the router
        for options in (plain, no_ca, site.client(password="wrong")):
            with pytest.raises(LoginRefused, match="accepts connections but refused this session"):
                async with LejonClient("didi", options):
                    pass


@pytest.mark.asyncio
async def test_the_cli_tells_a_refused_login_from_an_absent_daemon(
    site: Any, capsys: pytest.CaptureFixture[str]
) -> None:
    router = await Bus.open(site.router)
    try:
        plain = site.endpoint.replace("tls/", "tcp/")
        code = await asyncio.to_thread(main, ["state", "--connect", plain])
        assert code == 4
        assert "refused this session" in capsys.readouterr().err
    finally:
        await router.close()
    code = await asyncio.to_thread(main, ["state", "--connect", plain])  # nothing listens now
    assert code == 3
    err = capsys.readouterr().err
    assert "nothing listens" in err and "refused" not in err
