"""Over a real zenoh session: absurd figures are refused and leave nothing
behind, the queue is bounded and `cancel --all` answers in time, an ended path's outcome outlives
its events (a retry and a status query answer it)."""

from __future__ import annotations

import asyncio
import time
from typing import Any

import pytest

from schemas.drive import (
    Accepted,
    Cancel,
    Done,
    DriveState,
    PathStatus,
    Pause,
    Rejected,
    StateRequest,
    StatusReply,
    StatusRequest,
)
from schemas.figures import Translate
from services.drive_model.core import QUEUE_LIMIT

ABSURD: list[tuple[bytes, str]] = [
    (b'{"figures":[{"type":"curve","radius_cm":1e308,"angle_deg":90}]}', "figures[0].radius_cm"),
    (b'{"figures":[{"type":"translate","distance_cm":1e20}]}', "figures[0].distance_cm"),
    (b'{"figures":[{"type":"translate","distance_cm":1e308}]}', "figures[0].distance_cm"),
    (b'{"figures":[{"type":"translate","distance_cm":1e15}]}', "figures[0].distance_cm"),
    (b'{"figures":[{"type":"translate","distance_cm":1e-300}]}', "figures[0].distance_cm"),
    (b'{"figures":[{"type":"rotate","angle_deg":1e308}]}', "figures[0].angle_deg"),
    (b'{"figures":[{"type":"translate","distance_cm":10},{"type":"curve","radius_cm":50,"angle_deg":1e9}]}',
     "figures[1].angle_deg"),
]  # fmt: skip


@pytest.mark.asyncio
async def test_absurd_figures_are_refused_and_the_next_path_runs(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=2) as rig:
        for payload, field in ABSURD:
            reply = await rig.submit_raw(payload)
            assert isinstance(reply, Rejected) and reply.field == field, (payload, reply)
            assert "ticks of the rotation counter" in reply.rule or "outer wheel" in reply.rule
        state = await rig.state()
        assert (state.state, state.current, state.queue, state.queued_figures) == ("IDLE", None, [], 0)
        good = await rig.submit([Translate(20.0)], "good")
        assert good == Accepted("good", 0, 1)
        (end,) = await rig.terminals(1)
        assert end.kind == "finished" and end.command_id == "good"
        assert [(e.kind, e.command_id) for e in rig.seen] == [
            ("accepted", "good"),
            ("started", "good"),
            ("finished", "good"),
        ]  # nothing of the refused paths was ever queued, so nothing of them is cancelled later


@pytest.mark.asyncio
async def test_a_full_queue_refuses_and_cancel_all_answers_within_the_client_timeout(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=3) as rig:
        for i in range(QUEUE_LIMIT // 1000):
            first = [Translate(20000.0)] if i == 0 else []  # long enough for the pause to land in it
            reply = await rig.submit(first + [Translate(10.0)] * (1000 - len(first)), f"big-{i}")
            assert isinstance(reply, Accepted), reply
            if i == 0:  # hold the first figure, so that every figure still waits
                await rig.until("started")
                assert isinstance(await rig.control(Pause()), Done)
        full = await rig.submit([Translate(10.0)], "one-more")
        assert isinstance(full, Rejected) and full.field == "figures" and full.rule.startswith("queue full")
        raw = await rig.client.query_raw(rig.keys.state, None, timeout=2.0)
        assert len(raw) < 10_000  # a summary and a page, not 10,000 figures
        state: DriveState = await rig.ask(rig.keys.state, StateRequest(offset=8, limit=5), DriveState)
        assert state.queued_paths == 9 and [p.command_id for p in state.queue] == ["big-9"]
        terminals = asyncio.create_task(rig.terminals(QUEUE_LIMIT, timeout=30.0))
        start = time.monotonic()
        done = await rig.control(Cancel(all=True))  # the default client timeout is 2 s
        answered_s = time.monotonic() - start
        assert isinstance(done, Done) and len(done.affected) == 10
        ends = await terminals
        assert {(e.command_id, e.figure_index) for e in ends if e.kind == "cancelled"} >= {
            (f"big-{i}", j) for i in range(1, 10) for j in range(1000)
        }
        print(f"cancel --all of {QUEUE_LIMIT} figures answered in {answered_s * 1000:.0f} ms")
        state = await rig.state()
        assert (state.state, state.queued_figures) == ("IDLE", 0)


@pytest.mark.asyncio
async def test_a_retry_of_an_ended_path_is_answered_with_its_outcome(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=4) as rig:
        first = await rig.submit([Translate(20.0)], "retry-1")
        (end,) = await rig.terminals(1)
        again = await rig.submit([Translate(20.0)], "retry-1")
        assert isinstance(first, Accepted) and isinstance(again, Accepted)
        assert again.terminal == [end] and again.command_id == first.command_id
        status: StatusReply = await rig.ask(rig.keys.status, StatusRequest("retry-1"), StatusReply)
        assert status == PathStatus("retry-1", "ended", 1, [end])
        unknown: StatusReply = await rig.ask(rig.keys.status, StatusRequest("never"), StatusReply)
        assert unknown == PathStatus("never", "unknown")
        rig.capture.injected.add(b'{"command_id":"no spaces"}')
        bad: StatusReply = await rig.ask(rig.keys.status, b'{"command_id":"no spaces"}', StatusReply)
        assert isinstance(bad, Rejected) and bad.field == "command_id"
        assert [e.kind for e in rig.seen] == ["accepted", "started", "finished"]  # it did not run again
