"""Paths of small figures over zenoh: a leg the path's frame derives below the figures' ranges stands
(no motion, `finished`), so such paths end, figure by figure, and the drive-model goes on."""

from __future__ import annotations

import asyncio
import json
from collections import Counter
from pathlib import Path
from typing import Any

import pytest

from schemas.drive import TERMINAL_EVENTS, Accepted, PathStatus, StatusReply, StatusRequest
from schemas.figures import Rotate, Translate
from services.cli.main import main

WAIT_S = 60.0


async def lejon(*argv: str) -> int:
    """`lejon ARGV` in a thread: the CLI runs its own event loop, the daemon runs on this one."""
    return await asyncio.wait_for(asyncio.to_thread(main, list(argv)), WAIT_S)


@pytest.mark.asyncio
async def test_three_rotations_of_five_degrees_finish_with_wait(
    in_process: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "r5.json"
    file.write_text(json.dumps([{"type": "rotate", "angle_deg": 5}] * 3))
    async with in_process(mode="lockstep", seed=1) as rig:
        code = await lejon("path", str(file), "--id", "r5", "--wait", "--json", "--connect", rig.endpoint)
        events = [json.loads(line) for line in capsys.readouterr().out.splitlines() if line.strip()]
        assert code == 0, events
        terminal = Counter(e["figure_index"] for e in events if e["kind"] in TERMINAL_EVENTS)
        assert terminal == {0: 1, 1: 1, 2: 1}
        assert {e["kind"] for e in events if e["kind"] in TERMINAL_EVENTS} == {"finished"}
        state = await rig.state()
        assert state.state == "IDLE" and state.current is None
        status: StatusReply = await rig.ask(rig.keys.status, StatusRequest("r5"), StatusReply)
        assert isinstance(status, PathStatus) and status.status == "ended"
        # the drive-model goes on: reset-pose is allowed (IDLE), the next path runs
        assert (await rig.submit([Translate(10.0)], "next")).command_id == "next"  # type: ignore[union-attr]
        assert [e.kind for e in await rig.terminals(1)] == ["finished"]


@pytest.mark.asyncio
async def test_999_rotations_of_five_degrees_each_end_exactly_once(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=2) as rig:
        reply = await rig.submit([Rotate(5.0)] * 999, "many")
        assert isinstance(reply, Accepted)
        ends = await rig.terminals(999, timeout=240.0)  # bounded: fails instead of hanging
        assert Counter(e.figure_index for e in ends) == Counter(range(999))
        assert {e.kind for e in ends} == {"finished"}
        standing = sum(e.pose.theta_deg == 0.0 for e in ends)
        print(f"999 ROTATE 5°: {standing} stood (no motion), {999 - standing} drove a tick")
        assert 0 < standing < 999
        state = await rig.state()
        assert state.state == "IDLE" and state.queued_figures == 0
