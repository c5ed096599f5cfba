"""`lejon web` on the command line: its arguments, the token beyond loopback, started before the
daemon."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import sys
from pathlib import Path

import aiohttp
import pytest

from lejon_bus.errors import InvalidInput
from lejon_bus.session import BusOptions
from services.cli.main import main
from services.cli.web import parse_listen, parse_robots
from services.daemon import running_services

ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 20.0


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
    """Without a token it refuses to start (exit 2, before joining the bus)."""
    assert main(["web", "--listen", "0.0.0.0:0", "--connect", endpoint]) == 2
    err = capsys.readouterr().err
    assert "invalid token: required to listen on 0.0.0.0 beyond loopback" in err and "--insecure" in err


async def start_lejon_web(*argv: str) -> asyncio.subprocess.Process:
    return await asyncio.create_subprocess_exec(
        sys.executable, "-m", "services.cli.main", "web", *argv,
        stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip


async def line(stream: asyncio.StreamReader | None) -> str:
    assert stream is not None
    return (await asyncio.wait_for(stream.readline(), WAIT_S)).decode()


async def stopped(web: asyncio.subprocess.Process) -> int:
    if web.returncode is None:
        web.send_signal(signal.SIGTERM)
    return await asyncio.wait_for(web.wait(), WAIT_S)


@pytest.mark.asyncio
async def test_that_started_before_any_daemon_it_waits_and_then_serves(endpoint: str) -> None:
    """Start order does not matter: `lejon web` first says it waits, joins the daemon once it is
    up, and shows its robot; beyond loopback with --insecure it warns first; SIGTERM exits 0."""
    web = await start_lejon_web("--listen", "0.0.0.0:0", "--insecure", "--connect", endpoint)
    try:
        assert "warning: listening on 0.0.0.0 beyond loopback without --token (--insecure)" in await line(
            web.stderr
        )
        waiting = await line(web.stderr)
        assert waiting.startswith(f"lejon web: waiting: cannot reach a lejon daemon at {endpoint}")
        assert web.returncode is None
        options = BusOptions.for_daemon(listen=(endpoint,))
        async with running_services("didi", "didi", mode="lockstep", seed=7, bus=options):
            serving = await line(web.stdout)
            assert serving.startswith("lejon web: http://0.0.0.0:") and "every robot on the bus" in serving
            port = int(serving.split("/")[2].rpartition(":")[2])
            async with aiohttp.ClientSession() as http, http.ws_connect(f"http://127.0.0.1:{port}/ws") as ws:
                async with asyncio.timeout(WAIT_S):
                    async for message in ws:
                        robot = json.loads(message.data)["robots"].get("didi", {})
                        if robot.get("presence", {}).get("drive-model"):
                            break
            assert await stopped(web) == 0
    finally:
        await stopped(web)


@pytest.mark.asyncio
async def test_that_with_a_token_it_warns_not_and_waits(endpoint: str) -> None:
    web = await start_lejon_web("--listen", "0.0.0.0:0", "--token", "t", "--connect", endpoint)
    try:
        assert (await line(web.stderr)).startswith("lejon web: waiting: cannot reach a lejon daemon")
    finally:
        assert await stopped(web) == 0


def test_that_bad_input_exits_2_naming_the_field(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["web", "--listen", "nowhere"]) == 2
    assert "invalid listen" in capsys.readouterr().err
    assert main(["web", "--token", ""]) == 2
    assert "invalid token: must not be empty" in capsys.readouterr().err
