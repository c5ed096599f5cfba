"""The drive-model core without a bus: the 2006 report's 3.1 use cases, 3.3.3 states, the queue and
its rules (DIDI)."""

import msgspec
import pytest

from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.drive import (
    Accepted,
    Cancel,
    Clear,
    Done,
    MotionEvent,
    MotionReport,
    Pause,
    Rejected,
    ResetPose,
    Resume,
    SubmitPath,
)
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.profile import MoveMentorSettings
from schemas.steer import (
    LegReference,
    SteerCancel,
    SteeringFinished,
    SteeringParameters,
    SteerMove,
    SteerOdometry,
    SteerPause,
    SteerSetup,
)
from services.drive_model.core import DriveModelCore, Effect
from services.drive_model.loss import brake

DIDI = load_profile("didi")
PLAIN = msgspec.structs.replace(DIDI, movementor=MoveMentorSettings(enabled=False))
"""The queue's rules are tested with hand-made end poses: without MoveMentor's moves after them."""
T100, R90, C50 = Translate(100.0), Rotate(90.0), Curve(50.0, 90.0)


def live(controller: str | None = None) -> DriveModelCore:
    core = DriveModelCore(PLAIN, controller)  # type: ignore[arg-type]
    assert core.on_presence(steerer=True, rcx=True) == []
    return core


def odo(cid: str, idx: int, pose: Pose, tb: int = 1) -> SteerOdometry:
    return SteerOdometry(seq=tb, command_id=cid, figure_index=idx, time_base=tb, pose=pose,
                         ticks=WheelPair(0, 0), drift_error=0.0)  # fmt: skip


def fin(cid: str, idx: int, pose: Pose, tb: int = 20) -> SteeringFinished:
    return SteeringFinished(seq=tb, command_id=cid, figure_index=idx, time_base=tb, pose=pose,
                            ticks=WheelPair(0, 0))  # fmt: skip


def events(effects: list[Effect]) -> list[tuple[str, str, int]]:
    return [(e.kind, e.command_id, e.figure_index) for e in effects if isinstance(e, MotionEvent)]


def events_of(effects: list[Effect]) -> list[MotionEvent]:
    return [e for e in effects if isinstance(e, MotionEvent)]


def submit(core: DriveModelCore, *figures: Figure, cid: str | None = None) -> tuple[Accepted, list[Effect]]:
    reply, effects = core.submit(SubmitPath(list(figures), cid))
    assert isinstance(reply, Accepted), reply
    return reply, effects


def approx_pose(pose: Pose, x: float, y: float, theta: float) -> None:
    assert (pose.x_cm, pose.y_cm, pose.theta_deg) == pytest.approx((x, y, theta), abs=1e-9)


# -- set up and start a motion --------------------------------------------------------------------


def test_submit_sets_up_and_starts_the_first_figure_at_once() -> None:
    core = live()
    reply, effects = submit(core, T100)
    assert reply == Accepted("cmd-1", queue_position=0, figure_count=1)
    accepted, setup, move, started = effects
    assert isinstance(accepted, MotionEvent) and accepted.kind == "accepted"
    # table 1.3: G = 100 · TPC = 121.26 → 121 ticks per wheel, both forward at P_max = 7
    reference = LegReference("translate", 100.0)  # the leg's ideal path, for the lejon controller
    assert setup == SteerSetup(
        "cmd-1", 0, SteeringParameters(WheelPair(121, 121), WheelPair(1, 1), WheelPair(7, 7), 0.0, reference)
    )
    assert move == SteerMove("cmd-1", 0)
    assert isinstance(started, MotionEvent) and (started.kind, started.pose) == ("started", Pose())
    assert core.drive_state().state == "MOVING"
    assert core.drive_state().current is not None and core.drive_state().current.figure == T100  # type: ignore[union-attr]


def test_curve_setup_carries_table_1_5_and_the_chosen_controller() -> None:
    core = live("ppt1")
    _, effects = submit(core, C50)
    setup = effects[1]
    assert isinstance(setup, SteerSetup) and setup.controller == "ppt1"
    # (R ∓ l/2)·π/2·TPC = 85.24 → 85 and 105.24 → 105; v_inner = 6 · 0.895/1.105 = 4.86 → P = 2 (v = 5)
    assert setup.params.target_ticks == WheelPair(85, 105)
    assert setup.params.power == WheelPair(2, 7)
    assert setup.params.drift_setpoint == pytest.approx(6.0 - 6.0 * 0.895 / 1.105)


def test_no_figure_starts_until_steerer_and_rcx_are_both_alive() -> None:
    core = DriveModelCore(DIDI)
    reply, effects = submit(core, T100)
    assert reply.queue_position == 0
    assert events(effects) == [("accepted", "cmd-1", 0)]
    assert core.on_presence(steerer=True, rcx=False) == []
    assert core.drive_state().state == "IDLE"
    effects = core.on_presence(steerer=True, rcx=True)
    assert [type(e) for e in effects] == [SteerSetup, SteerMove, MotionEvent]
    assert core.drive_state().steerer_alive and core.drive_state().rcx_alive


# -- reports and the global pose ------------------------------------------------------------------


def test_odometry_gives_a_report_with_global_pose_and_errors() -> None:
    core = live()
    submit(core, T100)
    core.on_finished(fin("cmd-1", 0, Pose(100.0, 0.0, 90.0)))  # global: (100, 0, 90)
    submit(core, T100)
    (report,) = core.on_odometry(odo("cmd-2", 0, Pose(10.0, 0.5, 2.0), tb=3))
    assert isinstance(report, MotionReport)
    assert (report.command_id, report.figure_index, report.time_base, report.state) == (
        "cmd-2",
        0,
        3,
        "MOVING",
    )
    assert report.pose == Pose(10.0, 0.5, 2.0)
    approx_pose(report.global_pose, 100.0 - 0.5, 10.0, 92.0)  # rotated by 90°: (x, y) → (−y, x)
    assert (report.lateral_error_cm, report.directional_error_deg) == (0.5, 2.0)  # TRANSLATE: y and θ
    approx_pose(core.drive_state().pose, 99.5, 10.0, 92.0)
    assert core.drive_state().local_pose == Pose(10.0, 0.5, 2.0)


def test_stale_odometry_and_finished_are_ignored() -> None:
    core = live()
    submit(core, T100, R90, cid="a")
    before = core.drive_state()
    # odometry of a figure that does not run here: the steerer is told to cancel that very figure,
    # once (a cancel names its figure: the running one is never touched); nothing else changes
    assert core.on_odometry(odo("b", 0, Pose(1.0))) == [SteerCancel("b", 0)]
    assert core.on_odometry(odo("b", 0, Pose(2.0))) == []
    assert core.on_odometry(odo("a", 1, Pose(1.0))) == [SteerCancel("a", 1)]
    assert core.on_finished(fin("a", 1, Pose(1.0))) == []
    assert core.drive_state() == before
    core.control(Cancel("a"))
    assert core.on_odometry(odo("a", 0, Pose(1.0))) == [SteerCancel("a", 0)]  # coasting after the cancel


def test_finished_reports_local_and_global_pose_and_starts_the_next_figure_in_the_same_call() -> None:
    core = live()
    submit(core, T100, R90, cid="p")
    effects = core.on_finished(fin("p", 0, Pose(100.2, 0.5, 1.0)))
    finished, setup, move, started = effects
    assert isinstance(finished, MotionEvent) and finished.kind == "finished"
    assert finished.pose == finished.global_pose == Pose(100.2, 0.5, 1.0)
    assert finished.seq == 20  # the RCX sample of the SteeringFinished, to match rcx/truth
    # table 1.4: G = 90 · TPD = 90/9 = 10 ticks, left wheel backward
    assert isinstance(setup, SteerSetup) and setup.params.target_ticks == WheelPair(10, 10)
    assert setup.params.direction == WheelPair(-1, 1)
    assert move == SteerMove("p", 1)
    assert isinstance(started, MotionEvent) and started.global_pose == Pose(100.2, 0.5, 1.0)
    assert started.seq is None
    (last,) = core.on_finished(fin("p", 1, Pose(0.1, 0.0, 88.0)))
    assert isinstance(last, MotionEvent) and last.pose == Pose(0.1, 0.0, 88.0)
    # base (100.2, 0.5, 1°) ⊕ (0.1, 0, 88°): x = 100.2 + 0.1 cos 1°, y = 0.5 + 0.1 sin 1°, θ = 89°
    approx_pose(last.global_pose, 100.2 + 0.1 * 0.9998476952, 0.5 + 0.1 * 0.0174524064, 89.0)
    assert core.drive_state().state == "IDLE" and core.drive_state().current is None
    assert core.drive_state().pose == last.global_pose


# -- the queue ------------------------------------------------------------------------------------


def test_paths_run_in_fifo_order_and_are_never_interleaved() -> None:
    core = live()
    a, _ = submit(core, T100, R90, cid="a")
    b, eb = submit(core, C50, T100, cid="b")
    c, _ = submit(core, R90)
    assert [a.queue_position, b.queue_position, c.queue_position] == [0, 1, 2]
    assert events(eb) == [("accepted", "b", 0)]  # queued, not started
    assert [q.command_id for q in core.drive_state().queue] == ["b", "cmd-1"]
    started = []
    for cid, idx in [("a", 0), ("a", 1), ("b", 0), ("b", 1), ("cmd-1", 0)]:
        effects = core.on_finished(fin(cid, idx, Pose(1.0)))
        started += [(c, i) for k, c, i in events(effects) if k == "started"]
    assert started == [("a", 1), ("b", 0), ("b", 1), ("cmd-1", 0)]
    assert core.drive_state().state == "IDLE"


def test_a_retry_gets_the_first_accepted_and_is_never_queued_twice() -> None:
    core = live()
    first, _ = submit(core, T100, cid="job")
    submit(core, R90, cid="other")
    reply, effects = core.submit(SubmitPath([T100], "job"))
    assert reply == first and reply.queue_position == 0
    assert effects == []
    assert [q.command_id for q in core.drive_state().queue] == ["other"]


def test_a_used_id_with_different_content_is_refused_and_changes_nothing() -> None:
    core = live()
    submit(core, T100, cid="job")
    before = core.drive_state()
    reply, effects = core.submit(SubmitPath([T100, R90], "job"))
    assert reply == Rejected("command_id", "'job' is already used by a different path")
    assert effects == [] and core.drive_state() == before


def test_generated_ids_skip_ids_that_clients_chose() -> None:
    core = DriveModelCore(DIDI, id_prefix="dm")
    submit(core, T100, cid="dm-1")
    reply, _ = submit(core, T100)
    assert reply.command_id == "dm-2"


@pytest.mark.parametrize(
    ("figures", "cid", "field", "rule"),
    [
        ([T100, Curve(5.0, 90.0)], None, "figures[1].radius_cm",
         "must be at least l/2 = 5.25 cm (half the axle), got 5"),
        ([Translate(10.0, power=8)], None, "figures[0].power", "must be a power level from 0 to 7, got 8"),
        ([], None, "figures", "Expected `array` of length >= 1"),
        ([T100], "two words", "command_id", "Expected `str` matching regex '^[A-Za-z0-9_.:-]+$'"),
    ],
)  # fmt: skip
def test_invalid_submit_is_refused_naming_field_and_rule(
    figures: list[Figure], cid: str | None, field: str, rule: str
) -> None:
    core = live()
    submit(core, R90, cid="running")
    before = core.drive_state()
    reply, effects = core.submit(SubmitPath(figures, cid))
    assert reply == Rejected(field, rule)
    assert effects == [] and core.drive_state() == before
    assert submit(core, T100)[0] == Accepted("cmd-1", 1, 1)  # and it still serves the next one


# -- pause, resume -------------------------------------------------------------------------------


def test_pause_and_resume_a_motion() -> None:
    core = live()
    submit(core, T100, cid="p")
    core.on_odometry(odo("p", 0, Pose(20.0, 0.0, 0.0)))
    reply, effects = core.control(Pause())
    assert reply == Done("PAUSED", ["p"])
    assert effects[0] == SteerPause("p", 0)
    assert events(effects) == [("paused", "p", 0)] and effects[1].pose == Pose(20.0)  # type: ignore[union-attr]
    (report,) = core.on_odometry(odo("p", 0, Pose(21.0), tb=2))  # coasting while paused
    assert isinstance(report, MotionReport) and report.state == "PAUSED"
    reply, effects = core.control(Pause())
    assert reply == Rejected("state", "cannot pause in state PAUSED (allowed: cancel, fail, report, resume)")
    assert effects == []
    reply, effects = core.control(Resume())
    assert reply == Done("MOVING", ["p"])
    assert effects[0] == SteerMove("p", 0) and events(effects) == [("resumed", "p", 0)]


def test_pause_or_resume_without_a_running_figure_is_refused() -> None:
    core = live()
    assert core.control(Pause()) == (
        Rejected("state", "cannot pause in state IDLE (allowed: report, setup)"),
        [],
    )
    submit(core, T100)
    assert core.control(Resume()) == (
        Rejected("state", "cannot resume in state MOVING (allowed: cancel, fail, finish, pause, report)"),
        [],
    )


def test_finished_while_paused_still_finishes_the_figure() -> None:
    core = live()
    submit(core, T100, cid="p")
    core.control(Pause())
    assert events(core.on_finished(fin("p", 0, Pose(100.0)))) == [("finished", "p", 0)]
    assert core.drive_state().state == "IDLE"


# -- cancel, clear -------------------------------------------------------------------------------


def test_cancel_the_running_path_cancels_its_remaining_figures_and_starts_the_next_path() -> None:
    core = live()
    submit(core, T100, R90, C50, cid="a")
    submit(core, R90, cid="b")
    core.on_odometry(odo("a", 0, Pose(30.0, 1.0, 2.0)))
    reply, effects = core.control(Cancel("a"))
    assert reply == Done("MOVING", ["a"])  # b runs now
    assert effects[0] == SteerCancel("a", 0)
    assert events(effects) == [
        ("cancelled", "a", 0), ("cancelled", "a", 1), ("cancelled", "a", 2),
        ("started", "b", 0),
    ]  # fmt: skip
    first = effects[1]
    assert isinstance(first, MotionEvent) and first.pose == Pose(30.0, 1.0, 2.0)
    assert first.reason == "cancelled by a client"
    # the robot did drive 30 cm: the global pose keeps it
    assert core.drive_state().pose == Pose(30.0, 1.0, 2.0)
    assert core.control(Cancel("a")) == (
        Rejected("command_id", "no running or queued path has the id 'a'"),
        [],
    )


def test_cancel_a_queued_path_removes_it_and_leaves_the_running_one() -> None:
    core = live()
    submit(core, T100, cid="a")
    submit(core, R90, C50, cid="b")
    submit(core, R90, cid="c")
    reply, effects = core.control(Cancel("b"))
    assert reply == Done("MOVING", ["b"])
    assert events(effects) == [("cancelled", "b", 0), ("cancelled", "b", 1)]
    assert [q.command_id for q in core.drive_state().queue] == ["c"]
    assert core.drive_state().current.command_id == "a"  # type: ignore[union-attr]


def test_cancel_an_unknown_id_is_refused_and_changes_nothing() -> None:
    core = live()
    submit(core, T100, cid="a")
    before = core.drive_state()
    assert core.control(Cancel("nope")) == (
        Rejected("command_id", "no running or queued path has the id 'nope'"),
        [],
    )
    assert core.drive_state() == before


def test_cancel_all_and_clear() -> None:
    core = live()
    submit(core, T100, cid="a")
    submit(core, R90, cid="b")
    submit(core, C50, cid="c")
    reply, effects = core.control(Clear())
    assert reply == Done("MOVING", ["b", "c"])
    assert events(effects) == [("cancelled", "b", 0), ("cancelled", "c", 0)]
    assert {e.reason for e in effects if isinstance(e, MotionEvent)} == {"cleared"}
    submit(core, R90, cid="d")
    reply, effects = core.control(Cancel(all=True))
    assert reply == Done("IDLE", ["a", "d"])
    assert effects[0] == SteerCancel("a", 0)
    assert events(effects) == [("cancelled", "a", 0), ("cancelled", "d", 0)]
    assert core.control(Cancel(all=True)) == (Done("IDLE", []), [])
    assert core.control(Clear()) == (Done("IDLE", []), [])


def test_reset_pose_is_refused_while_a_figure_runs() -> None:
    core = live()
    submit(core, T100, cid="a")
    reply, _ = core.control(ResetPose())
    assert reply == Rejected("state", "cannot reset-pose in state MOVING while a figure runs")
    core.on_finished(fin("a", 0, Pose(99.0, 1.0, 3.0)))
    assert core.drive_state().pose == Pose(99.0, 1.0, 3.0)
    assert core.control(ResetPose()) == (Done("IDLE", []), [])
    assert core.drive_state().pose == Pose()


# -- presence, shutdown ---------------------------------------------------------------------------


def test_losing_the_steerer_fails_the_figure_and_cancels_the_rest_of_its_path() -> None:
    core = live()
    submit(core, T100, R90, cid="a")
    submit(core, C50, cid="b")
    core.on_odometry(odo("a", 0, Pose(40.0)))
    effects = core.on_presence(steerer=False, rcx=True)
    assert effects[0] == brake(1)  # the RCX brakes at once, not after its deadman
    assert effects[1] == SteerCancel("a", 0)
    failed, rest = effects[2], effects[3]
    assert isinstance(failed, MotionEvent) and (failed.kind, failed.reason) == ("failed", "steerer not alive")
    assert failed.pose == Pose(40.0)
    assert isinstance(rest, MotionEvent) and (rest.kind, rest.figure_index) == ("cancelled", 1)
    assert rest.reason == "figure 0 failed: steerer not alive"
    assert len(effects) == 4  # b waits
    assert core.drive_state().pose_uncertainty_cm == pytest.approx(2 * 6 / 1.21261, abs=1e-4)  # 9.9 cm
    assert core.control(ResetPose())[0] == Done("IDLE", []) and core.drive_state().pose_uncertainty_cm == 0.0
    assert core.drive_state().state == "IDLE" and [q.command_id for q in core.drive_state().queue] == ["b"]
    assert core.on_presence(steerer=True, rcx=False) == []
    assert events(core.on_presence(steerer=True, rcx=True)) == [("started", "b", 0)]


def test_a_stalled_figure_fails_and_the_next_path_starts() -> None:
    core = live()
    submit(core, T100, R90, cid="a")
    submit(core, C50, cid="b")
    core.on_odometry(odo("a", 0, Pose(12.0)))
    effects = core.on_stalled("no odometry")
    assert effects[:2] == [brake(1), SteerCancel("a", 0)]
    assert events(effects) == [("failed", "a", 0), ("cancelled", "a", 1), ("started", "b", 0)]
    failed = effects[2]
    assert isinstance(failed, MotionEvent) and (failed.reason, failed.pose) == ("no odometry", Pose(12.0))
    assert core.drive_state().pose == Pose(12.0)  # the robot did drive that far


def test_a_stall_outside_moving_changes_nothing() -> None:
    core = live()
    assert core.on_stalled("no odometry") == []  # IDLE
    submit(core, T100, cid="a")
    core.control(Pause())
    assert core.on_stalled("no odometry") == []  # PAUSED: no odometry is expected
    assert core.drive_state().state == "PAUSED"


def test_losing_both_names_both() -> None:
    core = live()
    submit(core, T100, cid="a")
    core.control(Pause())
    effects = core.on_presence(steerer=False, rcx=False)
    assert [e.reason for e in effects if isinstance(e, MotionEvent)] == ["steerer and rcx not alive"]


def test_shutdown_cancels_everything_and_accepts_nothing_more() -> None:
    core = live()
    submit(core, T100, R90, cid="a")
    submit(core, C50, cid="b")
    effects = core.shutdown("drive-model stopping")
    assert effects[0] == SteerCancel("a", 0)
    assert events(effects) == [("cancelled", "a", 0), ("cancelled", "a", 1), ("cancelled", "b", 0)]
    assert {e.reason for e in effects if isinstance(e, MotionEvent)} == {"drive-model stopping"}
    reply, effects = core.submit(SubmitPath([T100]))
    assert reply == Rejected("command_id", "the drive-model is shutting down and accepts no path")
    assert core.on_presence(steerer=True, rcx=True) == []


def test_old_ended_ids_are_forgotten_beyond_the_limit() -> None:
    core = DriveModelCore(DIDI)  # nobody alive: every path stays queued, none may be forgotten
    core._known.max_paths = 2
    for cid in "abc":
        submit(core, T100, cid=cid)
    assert core.submit(SubmitPath([R90], "a"))[0] == Rejected(
        "command_id", "'a' is already used by a different path"
    )
    core.control(Clear())
    submit(core, T100, cid="d")  # a, b, c ended: the oldest, a, was forgotten
    assert core.submit(SubmitPath([R90], "a"))[0] == Accepted("a", 1, 1)


# -- MoveMentor and goto --------------------------------------------------------------------------


def test_movementor_moves_run_under_the_figure_and_finished_carries_their_count() -> None:
    core = DriveModelCore(DIDI)  # MoveMentor on, as shipped
    core.on_presence(steerer=True, rcx=True)
    submit(core, Translate(50.0), cid="m")
    effects = core.on_finished(fin("m", 0, Pose(47.0, 0.0, 0.0)))  # 3 cm short: a correction move
    assert events(effects) == []  # no event: the figure is not finished
    setup = next(e for e in effects if isinstance(e, SteerSetup))
    assert (setup.command_id, setup.figure_index) == ("m", 0)
    assert setup.params.target_ticks == WheelPair(4, 4)  # 3 cm · TPC = 3.6 → 4 ticks, forward
    assert core.drive_state().state == "MOVING"
    (finished,) = core.on_finished(fin("m", 0, Pose(3.1, 0.0, 0.0)))
    assert isinstance(finished, MotionEvent) and finished.kind == "finished"
    assert finished.corrections == 1 and finished.reason == ""
    approx_pose(finished.pose, 50.1, 0.0, 0.0)  # the figure's pose: both of its legs composed
    assert finished.residual is not None and finished.residual.x_cm == pytest.approx(0.1)


def test_reports_and_a_failure_during_a_correction_move_carry_the_figures_pose() -> None:
    # the move's odometry starts at its own origin; a report and a `failed` within it say where the
    # figure is (47 cm driven + 1 cm of the move), not where the move is; the next figure starts at
    # the pose the robot reached
    core = DriveModelCore(DIDI)
    core.on_presence(steerer=True, rcx=True)
    submit(core, Translate(50.0), cid="m")
    submit(core, Translate(10.0), cid="n")
    core.on_finished(fin("m", 0, Pose(47.0, 0.0, 0.0)))  # 3 cm short: a correction move
    (report,) = core.on_odometry(odo("m", 0, Pose(1.0, 0.0, 0.0)))
    assert isinstance(report, MotionReport)
    approx_pose(report.pose, 48.0, 0.0, 0.0)
    approx_pose(report.global_pose, 48.0, 0.0, 0.0)
    _, effects = core.control(Pause())
    (paused,) = events_of(effects)
    approx_pose(paused.pose, 48.0, 0.0, 0.0)
    approx_pose(paused.global_pose, 48.0, 0.0, 0.0)  # the ended leg counted once
    _, effects = core.control(Resume())
    (resumed,) = events_of(effects)
    approx_pose(resumed.global_pose, 48.0, 0.0, 0.0)
    effects = core.on_stalled("stalled")
    failed = next(e for e in events_of(effects) if e.kind == "failed")
    approx_pose(failed.pose, 48.0, 0.0, 0.0)
    approx_pose(failed.global_pose, 48.0, 0.0, 0.0)
    assert events(effects)[-1] == ("started", "n", 0)
    (finished,) = events_of(core.on_finished(fin("n", 0, Pose(10.0, 0.0, 0.0))))
    approx_pose(finished.pose, 10.0, 0.0, 0.0)  # a new figure: its own origin
    approx_pose(finished.global_pose, 58.0, 0.0, 0.0)


def test_a_correction_that_gives_up_says_how_far_off_the_figure_ended() -> None:
    strict = msgspec.structs.replace(DIDI, movementor=MoveMentorSettings(max_moves=1, tolerance_cm=0.01))
    core = DriveModelCore(strict)
    core.on_presence(steerer=True, rcx=True)
    submit(core, Translate(50.0), cid="g")
    core.on_finished(fin("g", 0, Pose(48.0, 0.0, 0.0)))
    (finished,) = core.on_finished(fin("g", 0, Pose(1.5, 0.0, 0.0)))  # still 0.5 cm short
    assert isinstance(finished, MotionEvent) and finished.kind == "finished"  # the figure was driven
    assert finished.corrections == 1
    assert finished.reason == (
        "MoveMentor gave up after 1 moves: -0.50 cm along, +0.00 cm across, +0.0° off the commanded pose"
    )


def test_a_goto_is_planned_whole_at_submit_and_driven_leg_by_leg_under_one_figure() -> None:
    core = live()
    refused, effects = core.submit(SubmitPath([Translate(20.0), Goto(20.0, 0.0)]))
    assert refused == Rejected(
        "figures[1]", "goto: the path is at this pose already, there is nothing to drive"
    )
    assert effects == [] and core.drive_state().queue == []  # nothing queued, nothing started
    submit(core, Goto(0.0, 50.0, 0.0), cid="go")  # turn left 90°, drive 50 cm, turn right 90°
    first = core.on_finished(fin("go", 0, Pose(0.0, 0.0, 90.0)))
    setup = next(e for e in first if isinstance(e, SteerSetup))
    assert events(first) == [] and setup.params.reference is not None
    assert setup.params.reference.kind == "translate" and setup.params.reference.size == pytest.approx(50.0)
    second = core.on_finished(fin("go", 0, Pose(50.0, 0.0, 0.0)))
    assert events(second) == [] and next(e for e in second if isinstance(e, SteerSetup)).params.reference
    (finished,) = core.on_finished(fin("go", 0, Pose(0.0, 0.0, -90.0)))
    assert isinstance(finished, MotionEvent) and finished.kind == "finished"
    approx_pose(finished.global_pose, 0.0, 50.0, 0.0)
