"""The client library against the embedded daemon in lockstep, over a real loopback zenoh session."""

import asyncio

import pytest

from lejon_bus.client import LejonClient, PathHandle, Refused
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.drive import Done, MotionEvent
from schemas.figures import Curve, Figure, Rotate, Translate
from services.harness.lockstep import simulate

DIDI = load_profile("didi")
WAIT_S = 20.0


async def until(handle: PathHandle, kind: str, timeout: float = WAIT_S) -> MotionEvent:
    """The first event of `kind` of this path (already received or still to come)."""
    async for event in handle.stream(timeout):
        if event.kind == kind:
            return event
    raise AssertionError(f"{handle.command_id} ended without a {kind} event: {handle.events}")


@pytest.mark.asyncio
async def test_one_figure_finishes_at_the_harness_pose(daemon: BusOptions, seed: int) -> None:
    async with LejonClient("didi", daemon) as client:
        handle = await client.submit([Translate(50.0)])
        assert handle.command_id == "cmd-1" and handle.accepted.queue_position == 0
        (end,) = await handle.finished(timeout=WAIT_S)
        state = await client.state()
    expected = simulate(DIDI, [Translate(50.0)], seed=seed)
    assert end.kind == "finished"
    assert end.pose == end.global_pose == expected.odometry  # bit for bit, the same loop in process
    assert state.state == "IDLE" and state.pose == expected.odometry
    assert 40.0 < end.pose.x_cm < 65.0  # 50 cm, give or take coasting, quantisation and the PID


@pytest.mark.asyncio
async def test_a_path_gives_one_finished_per_figure_in_order(daemon: BusOptions, seed: int) -> None:
    path: list[Figure] = [Translate(30.0), Rotate(90.0), Curve(30.0, -45.0)]
    async with LejonClient("didi", daemon) as client:
        handle = await client.submit(path, "three")
        ends = await handle.finished(timeout=WAIT_S)
    assert [(e.kind, e.figure_index) for e in ends] == [("finished", 0), ("finished", 1), ("finished", 2)]
    assert [(e.kind, e.figure_index) for e in handle.events] == [
        ("accepted", 0),
        ("started", 0), ("finished", 0),
        ("started", 1), ("finished", 1),
        ("started", 2), ("finished", 2),
    ]  # fmt: skip
    expected = simulate(DIDI, path, seed=seed)
    assert ends[-1].global_pose == expected.odometry
    assert [e.pose for e in ends] == [f.odometry for f in expected.figures]


@pytest.mark.asyncio
async def test_two_clients_get_all_their_events_and_paths_never_interleave(daemon: BusOptions) -> None:
    path_a: list[Figure] = [Translate(20.0), Rotate(45.0), Translate(20.0)]
    path_b: list[Figure] = [Curve(20.0, 90.0), Translate(-10.0)]
    async with (
        LejonClient("didi", daemon) as a,
        LejonClient("didi", daemon) as b,
        LejonClient("didi", daemon) as watcher,
    ):
        everything = watcher.events()
        ha, hb = await asyncio.gather(a.submit(path_a, "path-a"), b.submit(path_b, "path-b"))
        assert sorted([ha.accepted.queue_position, hb.accepted.queue_position]) == [0, 1]
        ends_a, ends_b = await asyncio.gather(ha.finished(WAIT_S), hb.finished(WAIT_S))
        seen: list[MotionEvent] = []
        while sum(e.kind == "finished" for e in seen) < 5:
            seen.append(await everything.get(WAIT_S))
    assert [e.kind for e in ends_a + ends_b] == ["finished"] * 5
    for handle, n in ((ha, 3), (hb, 2)):
        assert [e.kind for e in handle.events] == ["accepted"] + ["started", "finished"] * n
        assert {e.command_id for e in handle.events} == {handle.command_id}
    started = [e.command_id for e in seen if e.kind == "started"]
    first = "path-a" if ha.accepted.queue_position == 0 else "path-b"
    second = "path-b" if first == "path-a" else "path-a"
    n_first = 3 if first == "path-a" else 2
    assert started == [first] * n_first + [second] * (5 - n_first)  # one path, then the other


@pytest.mark.asyncio
async def test_pause_resume_and_cancel_mid_figure(daemon: BusOptions) -> None:
    async with LejonClient("didi", daemon) as client:
        reports = client.reports()
        handle = await client.submit([Translate(20000.0), Translate(10.0)], "long")
        async with asyncio.timeout(WAIT_S):  # the first report is of time base 0, at the start
            while (moving := await reports.get(WAIT_S)).pose.x_cm <= 0.0:
                pass
        assert (moving.command_id, moving.state) == ("long", "MOVING")
        assert await client.pause() == Done("PAUSED", ["long"])
        paused = await until(handle, "paused")
        assert (await client.state()).state == "PAUSED"
        assert await client.resume() == Done("MOVING", ["long"])
        resumed = await until(handle, "resumed")
        assert resumed.pose.x_cm >= paused.pose.x_cm > 0.0
        assert await client.cancel("long") == Done("IDLE", ["long"])
        ends = await handle.finished(WAIT_S)
        state = await client.state()
    assert [(e.kind, e.reason) for e in ends] == [("cancelled", "cancelled by a client")] * 2
    assert 0.0 < ends[0].pose.x_cm < 20000.0  # it drove, then stopped short of the target
    assert ends[1].pose.x_cm == 0.0  # the second figure never started
    assert state.state == "IDLE" and state.pose == ends[0].global_pose


@pytest.mark.asyncio
async def test_a_retried_submit_is_not_queued_twice(daemon: BusOptions) -> None:
    async with LejonClient("didi", daemon) as client:
        first = await client.submit([Translate(30.0)], "job-1")
        again = await client.submit([Translate(30.0)], "job-1")
        assert again is first
        await first.finished(WAIT_S)
        late = await client.submit([Translate(30.0)], "job-1")
        assert late.accepted == first.accepted  # the first answer, though the path has ended
        with pytest.raises(Refused) as refused:
            await client.submit([Translate(31.0)], "job-1")
        state = await client.state()
    assert (refused.value.field, refused.value.rule) == (
        "command_id",
        "'job-1' is already used by a different path",
    )
    assert [e.kind for e in first.events] == ["accepted", "started", "finished"]
    assert state.queue == [] and state.current is None


@pytest.mark.asyncio
async def test_refused_requests_name_field_and_rule_and_the_next_one_is_served(daemon: BusOptions) -> None:
    async with LejonClient("didi", daemon) as client:
        with pytest.raises(Refused) as power:
            await client.submit([Translate(10.0), Translate(10.0, power=9)])
        with pytest.raises(Refused) as radius:
            await client.submit([Curve(4.0, 90.0)])
        with pytest.raises(Refused) as pause:
            await client.pause()
        with pytest.raises(Refused) as cancel:
            await client.cancel("nope")
        with pytest.raises(Refused) as bad_id:
            await client.submit([Translate(10.0)], "no spaces")
        handle = await client.submit([Translate(10.0)])
        (end,) = await handle.finished(WAIT_S)
    assert (power.value.field, power.value.rule) == (
        "figures[1].power",
        "must be a power level from 0 to 7, got 9",
    )
    assert radius.value.field == "figures[0].radius_cm"
    assert radius.value.rule == "must be at least l/2 = 5.25 cm (half the axle), got 4"
    assert (pause.value.field, pause.value.rule) == (
        "state",
        "cannot pause in state IDLE (allowed: report, setup)",
    )
    assert (cancel.value.field, cancel.value.rule) == (
        "command_id",
        "no running or queued path has the id 'nope'",
    )
    assert bad_id.value.field == "command_id"
    assert handle.command_id == "cmd-1" and end.kind == "finished"  # refused ones used no id


@pytest.mark.asyncio
async def test_clear_and_reset_pose(daemon: BusOptions) -> None:
    async with LejonClient("didi", daemon) as client:
        running = await client.submit([Translate(20000.0)], "runs")
        queued = await client.submit([Rotate(90.0), Translate(5.0)], "waits")
        assert queued.accepted.queue_position == 1
        assert await client.clear() == Done("MOVING", ["waits"])
        assert [(e.kind, e.reason) for e in await queued.finished(WAIT_S)] == [("cancelled", "cleared")] * 2
        with pytest.raises(Refused) as refused:
            await client.reset_pose()
        assert refused.value.rule == "cannot reset-pose in state MOVING while a figure runs"
        assert await client.cancel(all=True) == Done("IDLE", ["runs"])
        (end,) = await running.finished(WAIT_S)
        assert (await client.state()).pose == end.global_pose != (await client.state()).local_pose
        assert await client.reset_pose() == Done("IDLE", [])
        state = await client.state()
    assert (state.pose.x_cm, state.pose.y_cm, state.pose.theta_deg) == (0.0, 0.0, 0.0)


@pytest.mark.asyncio
async def test_activity_keeps_the_publication_order_of_reports_and_events(daemon: BusOptions) -> None:
    async with LejonClient("didi", daemon) as client:
        activity = client.activity()
        handle = await client.submit([Translate(20.0), Rotate(-90.0)], "ordered")
        await handle.finished(WAIT_S)
        seen: list[tuple[str, int]] = []
        async with asyncio.timeout(WAIT_S):
            async for message in activity:
                kind = message.kind if isinstance(message, MotionEvent) else "report"
                seen.append((kind, message.figure_index))
                if seen[-1] == ("finished", 1):
                    break
    events = [s for s in seen if s[0] != "report"]
    assert events == [("accepted", 0), ("started", 0), ("finished", 0), ("started", 1), ("finished", 1)]
    for index in (0, 1):  # every report of a figure lies between its started and its finished
        start, end = seen.index(("started", index)), seen.index(("finished", index))
        reports = [i for i, s in enumerate(seen) if s == ("report", index)]
        assert reports and start < min(reports) and max(reports) < end
