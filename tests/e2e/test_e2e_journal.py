"""Over a real zenoh session: a drive-model killed with SIGKILL and restarted on
the same journal never reuses an id, fails every accepted figure that had not ended exactly once
(reason: drive-model restarted), starts nothing by itself, and restores the pose, marked uncertain."""

from __future__ import annotations

import asyncio
from pathlib import Path
from typing import Any

import pytest
from test_e2e_processes import exit_code, listening

from schemas.drive import Accepted, DriveState, PathStatus, StatusReply, StatusRequest
from schemas.figures import Translate
from services.drive_model.core import RESTARTED


async def status(rig: Any, command_id: str) -> PathStatus:
    reply: StatusReply = await rig.ask(rig.keys.status, StatusRequest(command_id), StatusReply)
    assert isinstance(reply, PathStatus)
    return reply


async def until_gone(watch: Any, timeout: float = 10.0) -> None:
    async with asyncio.timeout(timeout):
        while (await watch.get(timeout)).alive:
            pass


@pytest.mark.asyncio
async def test_a_killed_drive_model_restarts_from_its_journal(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    args = (
        "--listen",
        endpoint,
        "--mode",
        "realtime",
        "--robot",
        "j1",
        "--state-dir",
        str(tmp_path / "state"),
    )
    first = daemon.start("first", tmp_path, *args)
    await listening(endpoint)
    async with client_at("j1", endpoint) as rig:
        await rig.ready()
        assert isinstance(await rig.submit([Translate(20.0)], "short"), Accepted)
        (end,) = await rig.terminals(1)
        assert end.kind == "finished"
        assert isinstance(await rig.submit([Translate(2000.0)], "long"), Accepted)
        assert isinstance(await rig.submit([Translate(10.0), Translate(10.0)], "queued"), Accepted)
        anonymous = await rig.submit([Translate(10.0)])
        assert isinstance(anonymous, Accepted) and anonymous.command_id == "cmd-1"
        while (await rig.reports.get(5.0)).command_id != "long":  # it moves
            pass
        watch = rig.client.watch_alive(rig.keys.alive("drive-model"))
        first.kill()
        assert await exit_code(first, 5.0) == -9
        await until_gone(watch)
        await watch.close()

        second = daemon.start("second", tmp_path, *args)
        state: DriveState = await rig.ready()
        assert (state.state, state.current, state.queue) == ("IDLE", None, [])  # nothing restarted
        assert state.pose_uncertain and state.pose.x_cm == pytest.approx(end.global_pose.x_cm)
        for command_id, figures in (("long", 1), ("queued", 2), ("cmd-1", 1)):
            ended = await status(rig, command_id)
            assert ended.status == "ended", ended
            assert [(e.kind, e.reason) for e in ended.terminal] == [("failed", RESTARTED)] * figures
        assert [e.kind for e in (await status(rig, "short")).terminal] == ["finished"]
        retry = await rig.submit([Translate(10.0), Translate(10.0)], "queued")
        assert isinstance(retry, Accepted) and [e.reason for e in retry.terminal] == [RESTARTED] * 2
        fresh = await rig.submit([Translate(5.0)])
        assert isinstance(fresh, Accepted) and fresh.command_id == "cmd-2"  # never cmd-1 again
        (end,) = await rig.terminals(1)
        while end.command_id != "cmd-2":  # the restore's `failed` events may reach us first
            (end,) = await rig.terminals(1)
        assert (end.command_id, end.kind) == ("cmd-2", "finished")

        second.terminate()  # a clean stop, then a third start: nothing is failed twice
        assert await exit_code(second, 5.0) == 0
        daemon.start("third", tmp_path, *args)
        await rig.ready()
        assert len((await status(rig, "long")).terminal) == 1
        assert [e.kind for e in (await status(rig, "cmd-2")).terminal] == ["finished"]
    assert "4 figures had not ended: failed" in daemon.log("second")
    assert "0 figures had not ended: failed" in daemon.log("third")
