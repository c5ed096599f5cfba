"""Pause, resume and cancel mid-figure on the wall clock, as the use cases of the 2006 report's 3.1 say."""

from __future__ import annotations

from typing import Any

import pytest

from schemas.drive import Accepted, Cancel, Done, MotionReport, Pause, Rejected, Resume
from schemas.figures import Rotate, Translate
from schemas.rcx import TruthPose


async def moving(rig: Any, time_bases: int) -> MotionReport:
    """The first report at or past `time_bases` of the running figure."""
    while (report := await rig.reports.get(5.0)).time_base < time_bases:
        pass
    assert report.state == "MOVING"
    return report


async def settled(rig: Any, samples: int = 10) -> list[TruthPose]:
    """The next `samples` true poses (one per time base)."""
    while rig.truth.get_nowait() is not None:
        pass
    return [await rig.truth.get(2.0) for _ in range(samples)]


@pytest.mark.asyncio
async def test_pause_floats_the_motors_and_resume_drives_the_rest(in_process: Any) -> None:
    async with in_process(mode="realtime", seed=8) as rig:
        assert await rig.submit([Translate(100.0)], command_id="pr") == Accepted("pr", 0, 1)
        await moving(rig, 4)
        assert await rig.control(Pause()) == Done("PAUSED", ["pr"])
        paused = await rig.until("paused")
        assert paused.command_id == "pr" and paused.pose.x_cm > 1.0
        assert isinstance(await rig.control(Pause()), Rejected)  # pre MOVING does not hold
        state = await rig.state()
        assert state.state == "PAUSED" and state.current is not None and state.current.command_id == "pr"
        poses = await settled(rig)
        assert poses[-1].pose == poses[-2].pose == poses[-3].pose  # floated and coasted out: standing
        while rig.reports.get_nowait() is not None:  # those sent before the steerer paused
            pass
        still = await settled(rig, 5)
        assert rig.reports.get_nowait() is None  # no report in 5 time bases of pause
        assert still[0].pose == poses[-1].pose
        assert await rig.control(Resume()) == Done("MOVING", ["pr"])
        assert (await rig.until("resumed")).command_id == "pr"
        finished = await rig.until("finished", timeout=15.0)
        assert 85.0 < finished.pose.x_cm < 120.0  # the remaining ticks were driven after the pause
        assert finished.pose.x_cm > paused.pose.x_cm + 20.0
        assert [e.kind for e in rig.seen] == ["accepted", "started", "paused", "resumed", "finished"]


@pytest.mark.asyncio
async def test_cancel_stops_the_motors_and_cannot_be_restarted(in_process: Any) -> None:
    async with in_process(mode="realtime", seed=9) as rig:
        await rig.submit([Translate(150.0), Rotate(90.0)], command_id="gone")
        await rig.submit([Translate(10.0)], command_id="queued")
        await moving(rig, 3)
        assert await rig.control(Cancel(command_id="queued")) == Done("MOVING", ["queued"])
        queued = await rig.until("cancelled")
        assert (queued.command_id, queued.figure_index) == ("queued", 0)
        reply = await rig.control(Cancel(command_id="gone"))
        assert isinstance(reply, Done) and reply.affected == ["gone"] and reply.state == "IDLE"
        ends = [await rig.until("cancelled"), await rig.until("cancelled")]
        assert [(e.command_id, e.figure_index) for e in ends] == [("gone", 0), ("gone", 1)]
        assert ends[0].pose.x_cm > 1.0 and ends[0].reason
        assert ends[0].global_pose == ends[0].pose  # the pose keeps what the robot drove
        poses = await settled(rig)
        assert poses[-1].pose == poses[-2].pose == poses[-3].pose  # braked: standing
        resumed = await rig.control(Resume())
        assert isinstance(resumed, Rejected) and resumed.field == "state"  # a cancelled motion is gone
        state = await rig.state()
        assert (state.state, state.current, state.queue) == ("IDLE", None, [])
        again = await rig.submit([Rotate(-45.0)], command_id="next")
        assert again == Accepted("next", 0, 1)
        assert (await rig.until("finished", timeout=15.0)).command_id == "next"
