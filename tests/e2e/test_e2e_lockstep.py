"""Figures over the bus in lockstep: poses, order, equality with the in-process harness, refusals."""

from __future__ import annotations

from typing import Any

import msgspec
import pytest
from msgspec.structs import astuple

from lejon_bus.figures import compose
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.drive import Accepted, Cancel, Clear, Done, Pause, Rejected, ResetPose, Resume
from schemas.figures import Curve, Figure, Rotate, Translate
from services.harness.lockstep import simulate

DIDI = load_profile("didi")


@pytest.mark.asyncio
async def test_one_figure_finishes_with_the_right_pose(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=1) as rig:
        reply = await rig.submit([Translate(100.0)], command_id="one")
        assert reply == Accepted("one", 0, 1)
        assert [(e.kind, e.figure_index) for e in [await rig.event(), await rig.event()]] == [
            ("accepted", 0),
            ("started", 0),
        ]
        finished = await rig.until("finished")
        expected = simulate(DIDI, [Translate(100.0)], seed=1)
        assert finished.command_id == "one"
        assert finished.pose == expected.figures[0].odometry  # bit for bit
        assert finished.global_pose == finished.pose  # first figure: global = local
        assert 85.0 < finished.pose.x_cm < 120.0  # ~100 cm: target ticks plus coasting, noisy robot
        assert abs(finished.pose.theta_deg) < 30.0
        state = await rig.state()
        assert (state.state, state.current, state.queue) == ("IDLE", None, [])
        assert state.pose == finished.global_pose
        reports = []
        while (report := rig.reports.get_nowait()) is not None:
            reports.append(report)
        assert reports, "a MotionReport every time base while moving"
        assert all(r.command_id == "one" and r.state == "MOVING" for r in reports)
        assert [r.time_base for r in reports] == sorted(r.time_base for r in reports)


PATH: list[Figure] = [Translate(40.0), Rotate(90.0), Curve(30.0, -60.0, power=5), Translate(-20.0)]


@pytest.mark.asyncio
async def test_a_path_gives_one_finished_per_figure_in_order(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=2) as rig:
        await rig.submit(PATH, command_id="path")
        ends = await rig.terminals(len(PATH))
        assert [(e.kind, e.figure_index) for e in ends] == [("finished", i) for i in range(len(PATH))]
        kinds = [(e.kind, e.figure_index) for e in rig.seen]
        assert kinds == [("accepted", 0)] + [
            x for i in range(len(PATH)) for x in (("started", i), ("finished", i))
        ]
        glob = Pose()
        for end in ends:
            glob = compose(glob, end.pose)
            # legs composed one by one (MoveMentor's too): equal up to the rounding of ⊕
            assert astuple(end.global_pose) == pytest.approx(astuple(glob), abs=1e-9)
        assert astuple((await rig.state()).pose) == pytest.approx(astuple(glob), abs=1e-9)


@pytest.mark.asyncio
@pytest.mark.parametrize(
    ("seed", "controller"), [(3, None), (5, "lejon"), (7, "ppt1"), (11, "open-loop"), (13, "lejon2006")]
)
async def test_lockstep_over_the_bus_equals_the_harness_bit_for_bit(
    in_process: Any, seed: int, controller: str | None
) -> None:
    expected = simulate(DIDI, PATH, controller=controller, seed=seed)  # type: ignore[arg-type]
    async with in_process(mode="lockstep", seed=seed, controller=controller) as rig:
        await rig.submit(PATH)
        ends = await rig.terminals(len(PATH))
        assert [e.pose for e in ends] == [f.odometry for f in expected.figures]
        assert [e.corrections for e in ends] == [f.corrections for f in expected.figures]
        assert ends[-1].global_pose == expected.odometry
        assert ends[-1].seq is not None
        while (truth := await rig.truth.get(5.0)).seq < ends[-1].seq + 1:
            pass  # the true pose after the step with the finishing sample's command
        assert truth.seq == ends[-1].seq + 1
        assert truth.pose == expected.truth
        assert rig.truth.get_nowait() is None  # in lockstep the RCX does not step past the path's end


@pytest.mark.asyncio
async def test_a_pause_in_lockstep_changes_nothing_of_the_figure(in_process: Any) -> None:
    # The RCX holds the sample while the steerer answers it idle; after the resume the steerer
    # answers that same sample, so the figure ends as if never paused, bit for bit.
    figure = Translate(3000.0, power=2)  # long enough for the pause to land in it, even under load
    expected = simulate(DIDI, [figure], seed=12).figures[0]
    async with in_process(mode="lockstep", seed=12) as rig:
        await rig.submit([figure], command_id="held")
        while (await rig.reports.get(5.0)).time_base < 10:
            pass
        assert await rig.control(Pause()) == Done("PAUSED", ["held"])
        await rig.until("paused")
        assert await rig.control(Resume()) == Done("MOVING", ["held"])
        finished = await rig.until("finished", timeout=20.0)
        assert finished.pose == expected.odometry
        assert [e.kind for e in rig.seen] == ["accepted", "started", "paused", "resumed", "finished"]


@pytest.mark.asyncio
async def test_a_retried_submit_is_not_queued_twice(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=4) as rig:
        first = await rig.submit([Translate(30.0), Rotate(45.0)], command_id="retry-1")
        again = await rig.submit([Translate(30.0), Rotate(45.0)], command_id="retry-1")
        other = await rig.submit([Translate(31.0)], command_id="retry-1")
        assert isinstance(other, Rejected) and other.field == "command_id"
        ends = await rig.terminals(2)
        assert [e.kind for e in ends] == ["finished", "finished"]
        # the retry is the first answer with the terminal events the path had when it was asked:
        # none, one or (in lockstep the path may end before the retry arrives) both
        assert isinstance(again, Accepted) and again.terminal == ends[: len(again.terminal)]
        assert msgspec.structs.replace(again, terminal=[]) == first
        late = await rig.submit([Translate(30.0), Rotate(45.0)], command_id="retry-1")
        assert isinstance(late, Accepted)  # still the first answer after it ran, with its outcome,
        assert late == msgspec.structs.replace(first, terminal=ends)  # and it does not run again
        marker = await rig.submit([Translate(5.0)], command_id="marker")
        assert isinstance(marker, Accepted)
        await rig.terminals(1)
        accepted = [e.command_id for e in rig.seen if e.kind == "accepted"]
        assert accepted == ["retry-1", "marker"]
        assert [e.command_id for e in rig.seen if e.kind == "started"] == ["retry-1", "retry-1", "marker"]


BAD_SUBMITS: list[tuple[bytes, str, str]] = [
    (b"{not json", "message", "not valid JSON"),
    (b'{"figures":[{"type":"jump","distance_cm":10}]}', "figures[0].type", "Invalid value 'jump'"),
    (b'{"figures":[{"type":"translate","distance_cm":NaN}]}', "message", "not valid JSON"),
    (b'{"figures":[{"type":"translate","distance_cm":1e999}]}', "figures[0].distance_cm", "out of range"),
    (b'{"figures":[{"type":"translate","distance_cm":0}]}', "figures[0].distance_cm", "must not be zero"),
    (b'{"figures":[{"type":"rotate","angle_deg":0.0}]}', "figures[0].angle_deg", "must not be zero"),
    (b'{"figures":[{"type":"curve","radius_cm":3.0,"angle_deg":90}]}', "figures[0].radius_cm", ""),
    (b'{"figures":[{"type":"translate","distance_cm":10,"power":9}]}', "figures[0].power", ""),
    (b'{"figures":[]}', "figures", "length >= 1"),
    (b'{"figures":[{"type":"translate","distance_cm":10}],"command_id":"a/b"}', "command_id", "regex"),
]


@pytest.mark.asyncio
async def test_every_bad_input_is_refused_changes_nothing_and_the_next_command_is_served(
    in_process: Any,
) -> None:
    async with in_process(mode="lockstep", seed=5) as rig:
        await rig.submit([Translate(20.0)], command_id="before")
        await rig.terminals(1)
        before = await rig.state()
        for payload, field, rule in BAD_SUBMITS:
            reply = await rig.submit_raw(payload)
            assert isinstance(reply, Rejected), payload
            assert reply.field == field, (payload, reply)
            assert rule.lower() in reply.rule.lower(), (payload, reply)
        radius = await rig.submit_raw(b'{"figures":[{"type":"curve","radius_cm":3.0,"angle_deg":90}]}')
        assert isinstance(radius, Rejected) and "5.25" in radius.rule  # l/2 of DIDI
        for payload, field in [
            (b'{"type":"cancel","command_id":"nope"}', "command_id"),
            (b'{"type":"cancel"}', "command_id"),
            (b'{"type":"warp"}', "type"),
            (b"[1,2", "message"),
        ]:
            reply = await rig.control(payload)
            assert isinstance(reply, Rejected) and reply.field == field, (payload, reply)
        for request in (Pause(), Resume()):  # nothing moves: the 2006 report's preconditions refuse them
            reply = await rig.control(request)
            assert isinstance(reply, Rejected) and reply.field == "state"
        # garbage on the internal keys is logged and refused by the services
        rig.inject(rig.keys.steer_command, b'{"type":"setup"}')
        rig.inject(rig.keys.steer_finished, b"{}")
        rig.inject(rig.keys.motors, b'{"seq":0,"motors":[]}')
        rig.inject(rig.keys.steer_odometry, b"null")
        after = await rig.state()
        assert (after.state, after.current, after.queue, after.pose) == (
            before.state,
            before.current,
            before.queue,
            before.pose,
        )
        assert [e.kind for e in rig.seen] == ["accepted", "started", "finished"]
        reply = await rig.submit([Translate(20.0)], command_id="after")
        assert reply == Accepted("after", 0, 1)
        assert [e.kind for e in await rig.terminals(1)] == ["finished"]


@pytest.mark.asyncio
async def test_clear_cancel_all_and_reset_pose(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=6) as rig:
        assert await rig.control(ResetPose()) == Done("IDLE", [])
        await rig.submit([Translate(10.0)], command_id="a")
        await rig.terminals(1)
        assert (await rig.state()).pose != Pose()
        assert await rig.control(ResetPose()) == Done("IDLE", [])
        assert (await rig.state()).pose == Pose()
        assert await rig.control(Clear()) == Done("IDLE", [])
        reply = await rig.control(Cancel(all=True))
        assert reply == Done("IDLE", [])
