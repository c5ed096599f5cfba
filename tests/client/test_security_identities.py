"""Identities behind the secure router (deploy/zenoh/router-acl.json5 with a throw-away CA): each
user queries the drive-model only on its own keys, so that nobody can act as another, by trying:
another's key, the bare key, another's name in the body; and the roles of the ACL are the
drive-model's (an observer only looks, an operator cannot touch another's path)."""

from __future__ import annotations

import shutil
from typing import Any

import pytest

from lejon_bus.bridge import Bus, NoReply
from lejon_bus.client import LejonClient, NoDaemon, Refused
from lejon_bus.keys import Keys
from schemas.drive import DriveState, Rejected, SubmitPath, SubmitReply
from schemas.estop import EStopCheckIn
from schemas.figures import Translate
from services.daemon import running_services

K = Keys("didi")
WAIT_S = 20.0
ROLES: Any = {"teacher": "supervisor", "guest": "observer"}

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl binary")


def login(site: Any, user: str) -> Any:
    return site.client(user, f"change-me-{user}")


async def reachable(bus: Bus) -> None:
    """Until the robot's queryables are known to the router (declarations travel asynchronously)."""
    for _ in range(50):
        try:
            await bus.query(K.state, None, DriveState, timeout=0.3)
            return
        except NoReply:
            continue
    raise AssertionError("no state through the router")


@pytest.mark.asyncio
async def test_nobody_can_act_as_another_user(site: Any) -> None:
    async with (
        running_services("didi", "didi", mode="lockstep", seed=5, bus=site.router, roles=ROLES),
        LejonClient("didi", login(site, "alice"), timeout=5.0) as alice,
        LejonClient("didi", login(site, "bob"), timeout=5.0) as bob,
        LejonClient("didi", login(site, "guest"), timeout=5.0) as guest,
    ):
        assert (alice.client, bob.client, guest.client) == ("alice", "bob", "guest")  # the logins
        await reachable(alice.bus)
        far = await alice.submit([Translate(20000.0)], "a-far")
        assert (await bob.status("a-far")).client == "alice"

        # bob tries to be alice: her key, the bare key, her name in his own key's body
        as_alice = SubmitPath([Translate(10.0)], "b-forged", client="alice")
        for key in (K.submit_as("alice"), K.submit):
            with pytest.raises(NoReply):  # the router never lets the query through
                await bob.bus.query(key, as_alice, SubmitReply, timeout=1.0)
        reply = await bob.bus.query(K.submit_as("bob"), as_alice, SubmitReply, timeout=5.0)
        assert reply == Rejected("client", "a request on 'bob''s key may not speak as 'alice'")
        async with LejonClient("didi", login(site, "bob"), timeout=1.0, client="alice") as fake:
            with pytest.raises(NoDaemon, match="access control denies lejon/didi/drive/control/alice"):
                await fake.cancel("a-far")
        assert (await alice.status("b-forged")).status == "unknown"

        with pytest.raises(Refused, match="a-far is alice's path"):
            await bob.cancel("a-far")
        with pytest.raises(NoDaemon):  # an observer has no key to submit on
            await guest.submit([Translate(10.0)])
        assert (await guest.state()).current is not None

        assert (await alice.cancel("a-far")).affected == ["a-far"]
        assert (await far.finished(WAIT_S))[0].kind == "cancelled"


@pytest.mark.asyncio
async def test_an_estop_check_in_cannot_be_forged(site: Any) -> None:
    """bob releases alice's e-stop: the robot never hears it; bob's own check-in after it arrives."""
    router = await Bus.open(site.router)
    try:
        robot = await Bus.open(login(site, "robot"))
        bob = await Bus.open(login(site, "bob"))
        try:
            check_ins = robot.subscribe(K.estop_endpoints, EStopCheckIn)
            for _ in range(50):  # until bob's check-ins reach the robot (declarations travel async)
                bob.publish(K.estop_endpoint("bob"), EStopCheckIn("bob", 1.0))
                try:
                    await check_ins.get(0.2)
                    break
                except TimeoutError:
                    continue
            else:
                raise AssertionError("bob's check-ins never reached the robot")
            while check_ins.get_nowait() is not None:
                pass
            bob.publish(K.estop_endpoint("alice"), EStopCheckIn("alice", 1.0, pressed=False))
            heard: list[EStopCheckIn] = []
            for _ in range(50):  # bob's own check-ins, after the forged one, until one arrives
                bob.publish(K.estop_endpoint("bob"), EStopCheckIn("bob", 2.0))
                try:
                    heard.append(await check_ins.get(0.2))
                    break
                except TimeoutError:
                    continue
            while (more := check_ins.get_nowait()) is not None:
                heard.append(more)
            assert heard and {c.endpoint for c in heard} == {"bob"}  # alice's forged one never came
        finally:
            await bob.close()
            await robot.close()
    finally:
        await router.close()
