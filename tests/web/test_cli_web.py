"""`lejon web` on the command line: its arguments, the token beyond loopback, no bus."""

from __future__ import annotations

import pytest

from lejon_bus.errors import InvalidInput
from services.cli.main import main
from services.cli.web import parse_listen, parse_robots


@pytest.mark.parametrize(
    ("text", "expected"),
    [("127.0.0.1:8080", ("127.0.0.1", 8080)), ("[::1]:0", ("::1", 0)), ("localhost:9", ("localhost", 9))],
    ids=["ipv4", "ipv6-any-port", "name"],
)
def test_that_listen_takes_host_and_port(text: str, expected: tuple[str, int]) -> None:
    assert parse_listen(text) == expected


@pytest.mark.parametrize("text", ["8080", "host:", ":80", "host:70000", "host:http"])
def test_that_a_bad_listen_is_refused_by_name(text: str) -> None:
    with pytest.raises(InvalidInput) as error:
        parse_listen(text)
    assert error.value.field == "listen"


def test_that_robots_are_key_chunks() -> None:
    assert parse_robots(None) is None
    assert parse_robots("didi, r2") == ["didi", "r2"]
    for bad, field in ((",", "robots"), ("a/b", "robot")):
        with pytest.raises(InvalidInput) as error:
            parse_robots(bad)
        assert error.value.field == field


def test_that_listening_beyond_loopback_needs_a_token_or_insecure(
    capsys: pytest.CaptureFixture[str], endpoint: str
) -> None:
    """Nothing listens on `endpoint`: without a token it refuses to start (exit 2, before joining the
    bus); with --insecure it warns and then cannot join the bus (exit 3)."""
    assert main(["web", "--listen", "0.0.0.0:0", "--connect", endpoint]) == 2
    err = capsys.readouterr().err
    assert "invalid token: required to listen on 0.0.0.0 beyond loopback" in err and "--insecure" in err
    assert main(["web", "--listen", "0.0.0.0:0", "--insecure", "--connect", endpoint]) == 3
    err = capsys.readouterr().err
    assert "warning: listening on 0.0.0.0 beyond loopback without --token (--insecure)" in err
    assert "cannot join the bus" in err
    assert main(["web", "--listen", "0.0.0.0:0", "--token", "t", "--connect", endpoint]) == 3
    assert "warning" not in capsys.readouterr().err


def test_that_bad_input_exits_2_naming_the_field(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["web", "--listen", "nowhere"]) == 2
    assert "invalid listen" in capsys.readouterr().err
    assert main(["web", "--token", ""]) == 2
    assert "invalid token: must not be empty" in capsys.readouterr().err
