"""The page's fleet view (services.web.view): coalescing, thinning, the commanded path."""

from __future__ import annotations

import pytest

from lejon_bus.figures import compose, target_pose
from lejon_bus.navigation import path_target_poses
from schemas.common import Pose
from schemas.drive import CurrentFigure, DriveState, MotionEvent, MotionReport, QueuedPath
from schemas.figures import Curve, Rotate, Translate
from services.web.view import TRACK_POINTS, FleetView


def report(x: float, y: float = 0.0, time_base: int = 0, command_id: str = "cmd-1") -> MotionReport:
    pose = Pose(x, y, 0.0)
    return MotionReport(command_id, 0, time_base, "MOVING", pose, pose, 0.0, 0.0)


def event(kind: str, command_id: str = "cmd-1", index: int = 0) -> MotionEvent:
    return MotionEvent(kind, command_id, index, Pose(), Pose())  # type: ignore[arg-type]


def test_that_many_reports_between_two_ticks_make_one_update_with_the_latest_pose() -> None:
    view = FleetView(["didi"])
    view.take_updates()
    for k in range(50):
        view.on_report("didi", report(k * 0.3, time_base=k), rx_ms=1000.0 + k)
    updates = view.take_updates()
    assert list(updates) == ["didi"]
    update = updates["didi"]
    assert update["report"]["time_base"] == 49
    assert update["pose"] == [14.7, 0.0, 0.0]
    assert update["rx_ms"] == 1049.0
    # a point only after 0.5 cm of travel: 0, 0.6, 1.2, ... (every second report of 0.3 cm)
    assert update["track"][:3] == [(0.0, 0.0), (0.6, 0.0), (1.2, 0.0)]
    assert len(update["track"]) == 25
    assert view.take_updates() == {}, "nothing new, nothing sent"


def test_that_a_fixed_list_ignores_other_robots_and_all_takes_any() -> None:
    fixed, every = FleetView(["didi"]), FleetView(None)
    for view in (fixed, every):
        view.on_report("other", report(1.0), 0.0)
        view.on_presence("third", "drive-model", True)
    assert set(fixed.robots) == {"didi"}
    assert set(every.robots) == {"other", "third"}
    assert every.take_state_requests() == ["other", "third"]


def test_that_truth_alone_adds_no_robot_and_an_unchanged_truth_is_not_news() -> None:
    view = FleetView(None)
    view.on_truth("ghost", Pose(1.0, 2.0, 3.0))
    assert view.robots == {}
    view.on_presence("didi", "rcx-sim", True)
    view.on_truth("didi", Pose(1.0, 2.0, 3.0))
    assert view.take_updates()["didi"]["truth"] == [1.0, 2.0, 3.0]
    view.on_truth("didi", Pose(1.0, 2.0, 3.0))
    assert view.take_updates() == {}


def test_that_a_jump_breaks_the_track_and_the_track_is_bounded() -> None:
    view = FleetView(["didi"])
    view.on_report("didi", report(10.0), 0.0)
    view.on_report("didi", report(0.0, 50.0), 0.0)  # e.g. after reset-pose
    assert view.take_updates()["didi"]["track"] == [(10.0, 0.0), None, (0.0, 50.0)]
    for k in range(TRACK_POINTS + 500):
        view.on_report("didi", report(k * 1.0, 50.0), 0.0)
    assert len(view.robots["didi"].track.points) == TRACK_POINTS
    assert len(view.take_updates()["didi"]["track"]) == TRACK_POINTS


def test_that_after_reset_pose_the_odometric_track_starts_again_at_the_origin_with_a_break() -> None:
    view = FleetView(["didi"])
    view.on_report("didi", report(5.0), 0.0)
    view.on_truth("didi", Pose(5.5, 0.0, 0.0))
    idle = DriveState("IDLE", None, [], Pose(5.0), Pose(5.0))
    view.on_state("didi", idle)  # after a figure: no break
    view.on_state("didi", DriveState("IDLE", None, [], Pose(), Pose()))  # reset-pose, 5 cm away
    view.on_state("didi", DriveState("IDLE", None, [], Pose(), Pose()))  # asked again: nothing new
    view.on_report("didi", report(3.0), 0.0)
    update = view.take_updates()["didi"]
    assert update["track"] == [(5.0, 0.0), None, (0.0, 0.0), (3.0, 0.0)]
    assert update["truth_track"] == [(5.5, 0.0)], "the robot did not move: the true track goes on"
    running = DriveState("MOVING", CurrentFigure("a", 0, Translate(9.0)), [], Pose(), Pose())
    view.on_state("didi", running)  # a figure that runs from the origin is not a reset
    assert view.take_updates()["didi"].get("track", []) == []


def test_that_a_snapshot_after_the_updates_holds_everything_and_the_next_updates_only_news() -> None:
    view = FleetView(["didi"])
    view.on_report("didi", report(0.0), 0.0)
    view.on_event("didi", event("started"), 5.0)
    view.take_updates()
    snapshot = view.snapshot()["didi"]
    assert snapshot["full"] and snapshot["track"] == [(0.0, 0.0)]
    assert [e["kind"] for e in snapshot["events"]] == ["started"]
    assert snapshot["state"] == "MOVING"
    view.on_event("didi", event("paused"), 6.0)
    update = view.take_updates()["didi"]
    assert [e["kind"] for e in update["events"]] == ["paused"]
    assert update["track"] == [] and update["state"] == "PAUSED"
    assert view.take_state_requests() == ["didi"], "every event asks for the drive state"


def test_that_the_commanded_path_starts_where_the_running_path_started() -> None:
    """A known path [T(100), C(30, 90), R(90)] at its second figure, half way round the curve,
    after a first figure that ended 2 cm short: the drawn path starts at the path's start as the
    commanded figures put it back (2 cm short of the origin), and holds every figure + the queue."""
    figures = [Translate(100.0), Curve(30.0, 90.0), Rotate(90.0)]
    view = FleetView(["didi"])
    view.remember("p1", figures)
    first_end = Pose(98.0, 0.0, 0.0)
    local = target_pose(Curve(30.0, 45.0))
    state = DriveState(
        "MOVING",
        CurrentFigure("p1", 1, figures[1]),
        [QueuedPath("p2", [Translate(-10.0)])],
        compose(first_end, local),
        local,
    )
    view.on_state("didi", state)
    commanded = view.take_updates()["didi"]["drive"]["commanded"]
    assert commanded["start"] == pytest.approx([-2.0, 0.0, 0.0], abs=0.01)
    assert [f["type"] for f in commanded["figures"]] == ["translate", "curve", "rotate", "translate"]
    assert not commanded["done"]
    end = path_target_poses(figures, Pose(*commanded["start"]))[-1]
    assert (end.x_cm, end.y_cm, end.theta_deg) == pytest.approx((128.0, 30.0, 180.0), abs=0.01)


def test_that_a_known_path_is_drawn_from_the_pose_it_started_at() -> None:
    """Odometry drifts: after six figures the robot is far from where the commanded figures say,
    so a path whose first `started` was seen is drawn from that pose, not back-computed."""
    figures = [Translate(100.0), Rotate(90.0), Translate(50.0)]
    view = FleetView(["didi"])
    view.remember("p1", figures)
    view.on_event("didi", MotionEvent("started", "p1", 0, Pose(), Pose(5.0, 1.0, 2.0)), 0.0)
    state = DriveState("MOVING", CurrentFigure("p1", 2, figures[2]), [], Pose(90.0, 30.0, 80.0), Pose())
    view.on_state("didi", state)
    assert view.take_updates()["didi"]["drive"]["commanded"]["start"] == [5.0, 1.0, 2.0]


def test_that_an_unknown_running_path_draws_its_running_figure_and_the_last_path_stays_faded() -> None:
    view = FleetView(["didi"])
    local = Pose(10.0, 0.0, 0.0)
    state = DriveState("MOVING", CurrentFigure("other", 0, Rotate(90.0)), [], Pose(20.0, 5.0, 0.0), local)
    view.on_state("didi", state)
    commanded = view.take_updates()["didi"]["drive"]["commanded"]
    assert commanded["start"] == [10.0, 5.0, 0.0]
    assert commanded["figures"] == [{"type": "rotate", "angle_deg": 90.0, "power": None, "correct": None}]
    view.on_state("didi", DriveState("IDLE", None, [], Pose(20.0, 5.0, 90.0), Pose()))
    drive = view.take_updates()["didi"]["drive"]
    assert drive["current"] is None and drive["commanded"]["done"]
    assert drive["commanded"]["start"] == [10.0, 5.0, 0.0]
