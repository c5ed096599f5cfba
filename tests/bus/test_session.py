"""Bus options → zenoh config: the role defaults and the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import pytest
import zenoh

from lejon_bus.errors import InvalidInput
from lejon_bus.session import DEFAULT_ENDPOINT, BusOptions, make_config, open_session
from services.cli.common import add_bus_arguments, bus_options


def get(config: zenoh.Config, key: str) -> object:
    return json.loads(config.get_json(key))


def parse(role: str, *argv: str) -> BusOptions:
    parser = argparse.ArgumentParser()
    add_bus_arguments(parser, role)  # type: ignore[arg-type]
    return bus_options(parser.parse_args(list(argv)), role)  # type: ignore[arg-type]


def test_daemon_default_is_a_peer_listening_on_loopback_7447() -> None:
    options = parse("daemon")
    assert options.resolved() == ("peer", [], [DEFAULT_ENDPOINT])
    config = make_config(options)
    assert get(config, "mode") == "peer"
    assert get(config, "listen/endpoints") == [DEFAULT_ENDPOINT]
    assert get(config, "scouting/multicast/enabled") is False


def test_daemon_that_connects_listens_on_a_free_port() -> None:
    assert parse("daemon", "--connect", "tcp/127.0.0.1:9000").resolved() == (
        "peer",
        ["tcp/127.0.0.1:9000"],
        ["tcp/127.0.0.1:0"],
    )


def test_client_default_connects_to_loopback_7447_in_client_mode() -> None:
    options = parse("client")
    assert options.resolved() == ("client", [DEFAULT_ENDPOINT], [])
    assert get(make_config(options), "connect/endpoints") == [DEFAULT_ENDPOINT]


def test_explicit_options_win() -> None:
    options = parse(
        "client", "--zenoh-mode", "peer", "--connect", "tcp/10.0.0.1:1", "--connect", "tcp/10.0.0.2:2"
    )
    config = make_config(options)
    assert get(config, "mode") == "peer"
    assert get(config, "connect/endpoints") == ["tcp/10.0.0.1:1", "tcp/10.0.0.2:2"]
    assert options.to_args() == [
        "--zenoh-mode",
        "peer",
        "--connect",
        "tcp/10.0.0.1:1",
        "--connect",
        "tcp/10.0.0.2:2",
    ]


def test_config_file_is_the_base(tmp_path: Path) -> None:
    file = tmp_path / "z.json5"
    file.write_text('{ mode: "router", listen: { endpoints: ["tcp/127.0.0.1:0"] }, // comment\n}')
    config = make_config(parse("daemon", "--zenoh-config", str(file)))
    assert get(config, "mode") == "router"
    assert get(config, "listen/endpoints") == ["tcp/127.0.0.1:0"]
    config = make_config(parse("daemon", "--zenoh-config", str(file), "--zenoh-mode", "peer"))
    assert get(config, "mode") == "peer"


def test_bad_config_file_names_the_option(tmp_path: Path) -> None:
    file = tmp_path / "bad.json5"
    file.write_text("{ mode: ")
    with pytest.raises(InvalidInput) as info:
        make_config(parse("daemon", "--zenoh-config", str(file)))
    assert info.value.field == "zenoh-config"
    with pytest.raises(InvalidInput) as info:
        make_config(parse("daemon", "--zenoh-config", str(tmp_path / "missing.json5")))
    assert info.value.field == "zenoh-config"


def test_client_without_daemon_fails_to_open_at_once(endpoint: str) -> None:
    with pytest.raises(zenoh.ZError):
        open_session(BusOptions.for_client(connect=(endpoint,)))


def test_extra_settings_are_inserted() -> None:
    config = make_config(BusOptions.for_daemon(extra={"transport/link/tx/lease": "2000"}))
    assert get(config, "transport/link/tx/lease") == 2000
