"""The shipped zenoh configs load, and the access-control example does what its comments say."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from lejon_bus.bridge import Bus, NoReply
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions, make_config
from schemas.common import Pose
from schemas.drive import DriveState
from schemas.rcx import MotorCommand, MotorOutput

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
K = Keys("didi")


@pytest.mark.parametrize("name", ["peer", "router", "client", "router-acl"])
def test_every_config_loads(name: str) -> None:
    config = make_config(BusOptions.for_daemon(config_file=DEPLOY / "zenoh" / f"{name}.json5"))
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


def _acl_router_config(tmp_path: Path, endpoint: str) -> Path:
    users = tmp_path / "users.txt"
    users.write_text((DEPLOY / "zenoh" / "users.example.txt").read_text())
    text = (DEPLOY / "zenoh" / "router-acl.json5").read_text()
    text = text.replace("/etc/lejon/zenoh-users.txt", str(users)).replace("tcp/0.0.0.0:7447", endpoint)
    path = tmp_path / "router-acl.json5"
    path.write_text(text)
    return path


def _client(endpoint: str, user: str, password: str) -> BusOptions:
    return BusOptions.for_client(
        connect=(endpoint,), extra={"transport/auth/usrpwd": json.dumps({"user": user, "password": password})}
    )


@pytest.mark.asyncio
async def test_access_control_example_lets_an_operator_ask_but_not_drive_the_motors(
    tmp_path: Path, endpoint: str
) -> None:
    router = await Bus.open(BusOptions.for_daemon(config_file=_acl_router_config(tmp_path, endpoint)))
    robot = await Bus.open(_client(endpoint, "robot", "change-me-robot"))
    operator = await Bus.open(_client(endpoint, "operator", "change-me-operator"))
    try:
        state = DriveState("IDLE", None, [], Pose(), Pose())
        robot.serve_empty(K.state, lambda: state)
        motors = robot.subscribe(K.motors, MotorCommand)
        for _ in range(50):  # the queryable's declaration reaches the router asynchronously
            try:
                assert await operator.query(K.state, None, DriveState, timeout=0.3) == state
                break
            except NoReply:
                continue
        else:
            raise AssertionError("the operator got no state")
        float_ = MotorOutput("float")
        for seq in range(5):
            operator.publish(K.motors, MotorCommand(seq, (float_, float_)))
        robot.publish(K.motors, MotorCommand(99, (float_, float_)))  # the robot itself may
        assert (await motors.get(5.0)).seq == 99  # the operator's commands were denied
    finally:
        for bus in (operator, robot, router):
            await bus.close()


def test_a_wrong_password_cannot_open_a_client_session(tmp_path: Path, endpoint: str) -> None:
    import zenoh

    from lejon_bus.session import open_session

    router = open_session(BusOptions.for_daemon(config_file=_acl_router_config(tmp_path, endpoint)))
    try:
        with pytest.raises(zenoh.ZError):
            open_session(_client(endpoint, "operator", "wrong"))
    finally:
        router.close()  # type: ignore[no-untyped-call]


def test_users_example_holds_the_two_roles() -> None:
    lines = (DEPLOY / "zenoh" / "users.example.txt").read_text().split()
    assert [re.split(":", line)[0] for line in lines] == ["robot", "operator"]
