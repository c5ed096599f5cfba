"""Through the CLI and the client library: a retried `--wait` of an ended path
returns at once with that path's exit code, `lejon status ID` tells any path's outcome, and an
absurd figure is refused with exit 2 and no traceback."""

import asyncio
import json
import time

import pytest

from lejon_bus.client import LejonClient
from lejon_bus.session import BusOptions
from schemas.common import Pose
from schemas.drive import DriveState, QueuedPath
from schemas.figures import Translate
from services.cli.formatting import state_text
from services.cli.main import main

WAIT_S = 20.0


async def lejon(*argv: str) -> int:
    """`lejon ARGV` in a thread: the CLI runs its own event loop, the daemon runs on this one."""
    return await asyncio.wait_for(asyncio.to_thread(main, list(argv)), WAIT_S)


@pytest.mark.asyncio
async def test_a_second_send_wait_of_an_ended_path_returns_at_once(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    at = ["--connect", *daemon.connect]
    assert await lejon("send", "translate", "20", "--id", "retry-1", "--wait", *at) == 0
    first = capsys.readouterr().out.splitlines()
    start = time.monotonic()
    assert await lejon("send", "translate", "20", "--id", "retry-1", "--wait", "--timeout", "5", *at) == 0
    took = time.monotonic() - start
    again = capsys.readouterr().out.splitlines()
    assert [line.split()[0] for line in again] == ["finished"] and again[0] == first[-1]
    assert took < 5.0  # it did not wait for events that went by long ago (it used to wait for ever)
    assert await lejon("status", "retry-1", "--json", *at) == 0
    status = json.loads(capsys.readouterr().out)
    assert status["status"] == "ended" and [e["kind"] for e in status["terminal"]] == ["finished"]
    assert await lejon("status", "never-sent", *at) == 1
    assert capsys.readouterr().out == "never-sent unknown\n"


@pytest.mark.asyncio
async def test_a_retry_of_a_cancelled_path_exits_1_and_a_new_client_sees_its_outcome(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    at = ["--connect", *daemon.connect]
    async with LejonClient("didi", daemon) as client:
        # a first figure long enough (~10,000 time bases) for the cancel to land in it, even under load
        handle = await client.submit([Translate(20000.0), Translate(10.0)], "doomed")
        async for event in handle.stream(WAIT_S):
            if event.kind == "started":
                break
        await client.cancel("doomed")
        ends = await handle.finished(WAIT_S)
    assert [e.kind for e in ends] == ["cancelled", "cancelled"]
    assert await lejon("send", "translate", "200", "--id", "doomed", "--wait", *at) == 2  # not the same path
    assert "already used by a different path" in capsys.readouterr().err
    async with LejonClient("didi", daemon) as other:  # a fresh client, long after the events
        retry = await other.submit([Translate(20000.0), Translate(10.0)], "doomed")
        assert retry.done and await retry.finished(0.1) == ends
        status = await other.status("doomed")
    assert status.status == "ended" and status.terminal == ends
    assert await lejon("status", "doomed", *at) == 1


@pytest.mark.asyncio
async def test_an_absurd_figure_is_refused_with_exit_2(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    at = ["--connect", *daemon.connect]
    assert await lejon("send", "curve", "1e308", "90", *at) == 2
    assert capsys.readouterr().err.startswith("lejon: refused figures[0].radius_cm: must be from 5.25 to")
    assert await lejon("state", "--limit", "1000", *at) == 2
    assert "invalid limit" in capsys.readouterr().err
    assert await lejon("state", *at) == 0
    assert capsys.readouterr().out.startswith("state    IDLE")


def test_state_text_summarises_the_queue_and_says_when_the_pose_is_uncertain() -> None:
    state = DriveState(
        state="IDLE",
        current=None,
        queue=[QueuedPath("big", [Translate(10.0)] * 10, 1000)],
        pose=Pose(20.0),
        local_pose=Pose(),
        pose_uncertainty_cm=9.9,
        pose_uncertain=True,
        queue_offset=3,
        queued_paths=9,
        queued_figures=9000,
        queue_limit=10_000,
    )
    lines = state_text(state).splitlines()
    assert lines[1] == "queue    9 paths, 9000 figures waiting (limit 10000); paths 4-4 listed"
    assert lines[2].startswith("queued   big: translate(distance_cm=10), ") and lines[2].endswith(
        ", ... (1000 figures)"
    )
    assert lines[3].endswith("uncertain by up to 9.9 cm (reset-pose once measured)")
