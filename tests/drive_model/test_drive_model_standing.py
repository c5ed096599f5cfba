"""Legs a path's frame derives below the figures' ranges: they stand (no motion, `finished` with the
pose), and a handler never leaves the drive-model half-changed (DIDI: a ROTATE tick is 9°)."""

from collections import Counter

import msgspec

from lejon_bus.navigation import PathNavigator, leg, standing_at
from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.drive import TERMINAL_EVENTS, Accepted, MotionEvent, PathStatus, StatusRequest, SubmitPath
from schemas.figures import Curve, Rotate, Translate
from schemas.steer import SteeringFinished, SteerSetup
from services.drive_model.core import DriveModelCore, Effect

DIDI = load_profile("didi")
R5 = Rotate(5.0)


def live() -> DriveModelCore:
    core = DriveModelCore(DIDI)
    core.on_presence(steerer=True, rcx=True)
    return core


def fin(cid: str, idx: int, pose: Pose) -> SteeringFinished:
    return SteeringFinished(
        seq=1, command_id=cid, figure_index=idx, time_base=1, pose=pose, ticks=WheelPair(1, 1)
    )


def kinds(effects: list[Effect]) -> list[tuple[str, int]]:
    return [(e.kind, e.figure_index) for e in effects if isinstance(e, MotionEvent)]


def test_a_leg_within_half_a_tick_of_its_end_stands_either_way() -> None:
    one = leg(Rotate(5.0), Pose(0.0, 0.0, 5.0))  # figure 1 of three ROTATE 5°: from 5° to 10°
    assert standing_at(one, Pose(0.0, 0.0, 9.0), DIDI)  # 1° left, below 4.5° (half a tick)
    assert standing_at(one, Pose(0.0, 0.0, 12.0), DIDI)  # 2° beyond
    assert not standing_at(one, Pose(0.0, 0.0, 0.0), DIDI)  # 10° left: a tick
    line = leg(Translate(50.0), Pose(50.0, 0.0, 0.0))
    assert standing_at(line, Pose(99.7, 0.0, 0.0), DIDI)  # 0.3 cm < 0.41 cm
    assert not standing_at(line, Pose(99.5, 0.0, 0.0), DIDI)
    arc = leg(Curve(5.25, 90.0), Pose())  # the tightest curve: the outer wheel 10.5 cm from the ICC
    assert standing_at(arc, Pose(0.0, 0.0, 88.0), DIDI)  # 2° × 10.5 cm = 0.44 tick
    assert not standing_at(arc, Pose(0.0, 0.0, 87.0), DIDI)


def test_the_navigator_ends_a_standing_figure_without_motion() -> None:
    nav = PathNavigator(DIDI, [R5, R5, R5])
    assert not nav.standing
    assert nav.finished(Pose(0.0, 0.0, 9.0)) is not None  # one tick: 9°
    assert nav.standing  # figure 1 would need 1°
    end = nav.stand()
    assert end is not None and end.index == 1 and end.within and end.pose == Pose(0.0, 0.0, 9.0)
    assert not nav.standing  # figure 2: 6° left, a tick


def test_three_rotations_of_five_degrees_end_each_once_and_the_drive_model_goes_on() -> None:
    core = live()
    reply, effects = core.submit(SubmitPath([R5, R5, R5], "r5"))
    assert isinstance(reply, Accepted)
    assert kinds(effects) == [("accepted", 0), ("started", 0)]
    effects = core.on_finished(fin("r5", 0, Pose(0.0, 0.0, 9.0)))
    # figure 0 finished at 9°, figure 1 stands (1° left): started and finished, no motion;
    # figure 2 (6° left) is set up
    assert kinds(effects) == [("finished", 0), ("started", 1), ("finished", 1), ("started", 2)]
    events = [e for e in effects if isinstance(e, MotionEvent)]
    assert events[2].pose == Pose() and events[2].global_pose == Pose(0.0, 0.0, 9.0)
    setups = [e for e in effects if isinstance(e, SteerSetup)]
    assert [s.figure_index for s in setups] == [2]
    assert core.drive_state().state == "MOVING"
    status = core.status(StatusRequest("r5"))
    assert isinstance(status, PathStatus) and status.status == "running"
    effects = core.on_finished(fin("r5", 2, Pose(0.0, 0.0, 9.0)))
    assert kinds(effects) == [("finished", 2)]
    assert core.drive_state().state == "IDLE" and core.internal_errors == 0
    assert core.drive_state().pose.theta_deg == 18.0
    reply, effects = core.submit(SubmitPath([Translate(10.0)]))  # the next path runs
    assert isinstance(reply, Accepted) and kinds(effects) == [("accepted", 0), ("started", 0)]


def test_999_small_rotations_each_get_exactly_one_terminal_event() -> None:
    core = live()
    core.submit(SubmitPath([R5] * 999, "many"))
    terminal: Counter[int] = Counter()
    for _ in range(1000):  # bounded: at most one steered leg per figure
        state = core.drive_state()
        if state.state == "IDLE":
            break
        assert state.current is not None
        effects = core.on_finished(fin("many", state.current.figure_index, Pose(0.0, 0.0, 9.0)))
        terminal.update(
            e.figure_index for e in effects if isinstance(e, MotionEvent) and e.kind in TERMINAL_EVENTS
        )
    assert core.drive_state().state == "IDLE"
    assert sorted(terminal) == list(range(999)) and set(terminal.values()) == {1}
    assert all(e.kind == "finished" for e in core.path("many").outcome())  # type: ignore[union-attr]
    assert core.internal_errors == 0


def test_a_handler_that_raises_fails_its_figure_cleanly_and_the_next_path_runs() -> None:
    core = live()
    core.submit(SubmitPath([Translate(50.0), Translate(50.0)], "a"))
    core.submit(SubmitPath([Translate(20.0)], "b"))
    navigator = core.path("a").navigator  # type: ignore[union-attr]
    assert navigator is not None

    def broken() -> None:
        raise ZeroDivisionError("a defect")

    navigator.params = broken  # type: ignore[assignment,method-assign]
    effects = core.on_finished(fin("a", 0, Pose(50.0, 0.0, 0.0)))
    assert kinds(effects) == [("finished", 0), ("started", 1), ("failed", 1), ("started", 0)]
    failed = next(e for e in effects if isinstance(e, MotionEvent) and e.kind == "failed")
    assert "ZeroDivisionError: a defect" in failed.reason
    assert core.internal_errors == 1
    state = core.drive_state()
    assert state.state == "MOVING" and state.current is not None and state.current.command_id == "b"
    assert core.status(StatusRequest("a")).status == "ended"  # type: ignore[union-attr]
    outcome = [e.kind for e in core.path("a").outcome()]  # type: ignore[union-attr]
    assert outcome == ["finished", "failed"]


def test_a_path_in_the_figures_frame_never_stands() -> None:
    core = live()
    reply, _ = core.submit(msgspec.structs.replace(SubmitPath([R5, R5], "f"), frame="figure"))
    assert isinstance(reply, Accepted)
    effects = core.on_finished(fin("f", 0, Pose(0.0, 0.0, 9.0)))
    assert kinds(effects) == [("finished", 0), ("started", 1)]  # from where it stopped: 5° is a tick
