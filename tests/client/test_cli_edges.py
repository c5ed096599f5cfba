"""Edges of the client CLI over the embedded lockstep daemon: a heading no float can turn to, a
queue offset no list takes, and a reader that closes the pipe early."""

import asyncio
import json
import sys
from pathlib import Path

import msgspec
import pytest

from lejon_bus.bridge import Bus
from lejon_bus.client import LejonClient, Refused
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.drive import Rejected
from schemas.figures import Goto
from services.cli.common import ExitCode
from services.cli.main import main

WAIT_S = 20.0


async def lejon(*argv: str) -> int:
    """`lejon ARGV` in a thread: the CLI runs its own event loop, the daemon runs on this one."""
    return await asyncio.wait_for(asyncio.to_thread(main, list(argv)), WAIT_S)


@pytest.mark.asyncio
async def test_a_goto_heading_beyond_ten_turns_is_refused_naming_field_and_rule(
    daemon: BusOptions, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "far.json"
    file.write_text(json.dumps([{"type": "goto", "x_cm": 0, "y_cm": 0, "theta_deg": 1e308}]))
    assert await lejon("path", str(file), "--connect", *daemon.connect) == 2
    assert capsys.readouterr().err == (
        "lejon: refused figures[0].theta_deg: must be a heading from -3600 to 3600 degrees (10 turns), "
        "got 1e+308\n"
    )
    async with LejonClient("didi", daemon) as client:  # the drive-model refuses it too, moving nothing
        with pytest.raises(Refused) as refused:
            await client.submit([Goto(0.0, 0.0, -1e20)])
        assert refused.value.field == "figures[0].theta_deg"
        state = await client.state()
        assert (state.state, state.queue, state.pose.theta_deg) == ("IDLE", [], 0.0)


@pytest.mark.asyncio
async def test_a_state_offset_beyond_any_queue_is_refused_naming_field_and_rule(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    assert await lejon("state", "--offset", str(10**20), "--connect", *daemon.connect) == 2
    assert capsys.readouterr().err == "lejon: invalid offset: Expected `int` <= 2147483647\n"
    async with await Bus.open(daemon) as bus:  # another client, unchecked: the drive-model refuses
        raw = await bus.query_raw(Keys("didi").state, b'{"offset": 100000000000000000000}', timeout=WAIT_S)
    assert msgspec.json.decode(raw, type=Rejected) == Rejected("offset", "Expected `int` <= 2147483647")
    assert await lejon("state", "--offset", "2147483647", "--connect", *daemon.connect) == 0  # the top


@pytest.mark.asyncio
async def test_a_reader_that_closes_the_pipe_ends_the_cli_quietly(daemon: BusOptions) -> None:
    """`lejon send ... --wait --json | head -1`: the reader takes one line and goes; the CLI
    exits 141 (128 + SIGPIPE) and prints no traceback. The figure is long enough (20 m,
    hundreds of time bases even in lockstep) for the CLI to have a line left to write after the
    reader went: a short one may be over, all its lines in the pipe, before the reader closes it."""
    process = await asyncio.create_subprocess_exec(
        sys.executable,
        "-m",
        "services.cli.main",
        "send",
        "translate",
        "2000",
        "--wait",
        "--json",
        "--connect",
        *daemon.connect,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    assert process.stdout is not None and process.stderr is not None
    first = json.loads(await asyncio.wait_for(process.stdout.readline(), WAIT_S))
    assert first["kind"] == "accepted"
    process._transport.get_pipe_transport(1).close()  # type: ignore[attr-defined]  # as `head` exits
    err = await asyncio.wait_for(process.stderr.read(), WAIT_S)
    assert await asyncio.wait_for(process.wait(), WAIT_S) == ExitCode.PIPE_CLOSED
    assert b"Traceback" not in err and b"BrokenPipeError" not in err, err.decode()
