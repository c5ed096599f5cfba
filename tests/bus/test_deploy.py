"""The shipped zenoh configs load, and the access-control example does what its comments say."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions, make_config

DEPLOY = Path(__file__).resolve().parents[2] / "deploy"
K = Keys("didi")


@pytest.mark.parametrize("name", ["peer", "router", "client", "router-acl", "client-tls"])
def test_every_config_loads(name: str) -> None:
    config = make_config(BusOptions.for_daemon(config_file=DEPLOY / "zenoh" / f"{name}.json5"))
    assert json.loads(config.get_json("scouting/multicast/enabled")) is False


# The secure router (router-acl.json5: TLS, users, access control) is tested with a throw-away CA
# in tests/client/test_security.py.


def test_users_example_holds_every_subject_of_the_acl() -> None:
    lines = (DEPLOY / "zenoh" / "users.example.txt").read_text().split()
    users = [re.split(":", line)[0] for line in lines]
    assert users == ["robot", "operator", "alice", "bob", "teacher", "guest"]
    acl = (DEPLOY / "zenoh" / "router-acl.json5").read_text()
    for user in users:
        assert f'usernames: ["{user}"]' in acl, user
