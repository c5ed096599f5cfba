"""Paths in their own frame, goto and MoveMentor (lejon_bus.navigation), alone and driven."""

from __future__ import annotations

import itertools
import math

import msgspec
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import ORIGIN, compose, relative
from lejon_bus.kinematics import Constants
from lejon_bus.navigation import (
    ANGLE_EPSILON_DEG,
    PathNavigator,
    commanded_legs,
    correction,
    leg,
    legs_of,
    path_target_poses,
    steer,
    tolerance,
)
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.figures import Curve, Goto, Rotate, Translate
from schemas.profile import MoveMentorSettings
from services.harness.course import COURSE
from services.harness.lockstep import simulate

DIDI = load_profile("didi")
K = Constants.of(DIDI)


def test_goto_turns_to_face_the_target_drives_to_it_and_turns_to_its_heading() -> None:
    turn, drive, last = (one.figure for one in legs_of(Goto(30.0, 40.0, 180.0, power=5), ORIGIN))
    facing = math.degrees(math.atan2(40.0, 30.0))  # 53.13°
    assert isinstance(turn, Rotate) and isinstance(drive, Translate) and isinstance(last, Rotate)
    assert (turn.angle_deg, turn.power) == (pytest.approx(facing), 5)
    assert (drive.distance_cm, drive.power) == (pytest.approx(50.0), 5)  # 3-4-5
    assert last.angle_deg == pytest.approx(180.0 - facing)
    legs = legs_of(Goto(30.0, 40.0, 180.0, power=5), ORIGIN)
    end = legs[-1].end
    assert (end.x_cm, end.y_cm, end.theta_deg) == pytest.approx((30.0, 40.0, 180.0))


def test_goto_turns_the_short_way_and_from_where_the_path_is_commanded_to_be() -> None:
    start = Pose(10.0, 0.0, 170.0)  # facing backwards: the target behind it is 10° to the left
    turn, drive = (one.figure for one in legs_of(Goto(0.0, 0.0), start))  # no heading: no last turn
    assert isinstance(turn, Rotate) and turn.angle_deg == pytest.approx(10.0)
    assert isinstance(drive, Translate) and drive.distance_cm == pytest.approx(10.0)


def test_goto_refuses_nothing_to_drive_and_non_finite_targets() -> None:
    with pytest.raises(InvalidInput) as refused:
        legs_of(Goto(0.0, 0.0), ORIGIN, "figures[2]")
    assert refused.value.field == "figures[2]" and "nothing to drive" in refused.value.rule
    for bad in ('{"type":"goto","x_cm":1e400,"y_cm":0}', '{"type":"goto","x_cm":1,"y_cm":0,"theta_deg":NaN}'):
        with pytest.raises((msgspec.ValidationError, msgspec.DecodeError)):
            msgspec.json.decode(bad, type=Goto)
    with pytest.raises(ValueError, match="x_cm: must be a finite number"):
        Goto(math.inf, 0.0)


@given(
    st.floats(-300, 300),
    st.floats(-300, 300),
    st.floats(-720, 720),
    st.floats(-300, 300),
    st.floats(-300, 300),
)
@example(0.0, 0.0, 45.0 + 0.9e-6, 300.0, 300.0)  # a turn below ANGLE_EPSILON_DEG is skipped: 6.7e-6 cm off
def test_goto_legs_always_end_on_the_target(x0: float, y0: float, t0: float, x: float, y: float) -> None:
    start = Pose(x0, y0, t0)
    distance = math.hypot(x - x0, y - y0)
    if distance < 1e-6:
        return
    end = legs_of(Goto(x, y), start)[-1].end
    # a turn of at most ANGLE_EPSILON_DEG is no turn: the drive ends that far around the target
    miss = distance * math.radians(ANGLE_EPSILON_DEG) + 1e-9 * max(1.0, distance)
    assert math.hypot(end.x_cm - x, end.y_cm - y) <= miss
    for one in legs_of(Goto(x, y, 45.0), start)[:-1]:
        assert abs(getattr(one.figure, "angle_deg", 0.0)) <= 180.0  # every turn the short way


def test_a_path_is_commanded_in_its_own_frame() -> None:
    square = [Translate(50.0), Rotate(90.0)] * 4
    ends = path_target_poses(square)
    assert (ends[-1].x_cm, ends[-1].y_cm, ends[-1].theta_deg) == pytest.approx((0.0, 0.0, 360.0), abs=1e-9)
    # each leg starts where the one before is commanded to end, whatever the robot did
    legs = [one for figure_legs in commanded_legs(square) for one in figure_legs]
    assert all(a.end == b.start for a, b in itertools.pairwise(legs))


def test_a_leg_is_steered_from_where_the_robot_is_to_its_commanded_end() -> None:
    one = leg(Translate(100.0), Pose(50.0, 0.0, 90.0))  # commanded: from (50, 0) heading +y
    params = steer(one, Pose(51.0, 3.0, 92.0), DIDI)
    assert params.reference is not None
    start = params.reference.start  # the robot in the leg's frame: 3 cm along, 1 cm to the right
    assert (start.x_cm, start.y_cm, start.theta_deg) == pytest.approx((3.0, -1.0, 2.0))
    # the drift controllers drive what is left along the leg: 97 cm → round(97 · TPC) ticks
    assert params.target_ticks.left == round(97.0 * K.tpc)


def test_movementor_turns_a_heading_off_by_a_quantum_and_drives_off_the_along_track_error() -> None:
    one = leg(Translate(100.0), ORIGIN)
    position, heading = tolerance(DIDI, one.figure)
    assert (position, heading) == (K.q_s_cm, K.q_theta_curve_deg)  # q_s, q_θ = 1/DTPD (1.2.9, 1.2.10)
    assert correction(one, Pose(100.3, 1.0, 2.0), DIDI) is None  # within both: done
    # 4.5° off: half a point-rotation quantum, so one wheel turns alone (a pivot, R = l/2)
    pivot = correction(one, Pose(100.0, 0.0, K.q_theta_curve_deg), DIDI)
    assert pivot == Curve(DIDI.axle_cm / 2.0, -K.q_theta_curve_deg, power=1)
    assert correction(one, Pose(100.0, 0.0, -18.0), DIDI) == Rotate(18.0, power=1)
    back = correction(one, Pose(98.0, 0.0, 0.0), DIDI)
    assert isinstance(back, Translate) and back.distance_cm == pytest.approx(2.0) and back.power == 1
    assert correction(one, Pose(100.0, 3.0, 0.0), DIDI) is None  # across: left to the next leg
    spin = leg(Rotate(90.0), ORIGIN)
    assert tolerance(DIDI, spin.figure)[1] == K.q_theta_rotate_deg
    assert correction(spin, Pose(0.0, 0.5, 90.0), DIDI) is None  # 0.5 cm along its heading: within


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_movementor_ends_every_figure_within_its_tolerance_or_says_it_gave_up(seed: int) -> None:
    path: list[Translate | Rotate | Curve] = [
        Translate(60.0, power=7),
        Rotate(90.0, power=7),
        Curve(40.0, -90.0, power=5),
        Translate(-30.0),
    ]
    result = simulate(DIDI, path, seed=seed)
    pose = ORIGIN
    ends = path_target_poses(path)
    for figure, local, target in zip(path, result.figures, ends, strict=True):
        pose = compose(pose, local.odometry)
        error = relative(target, pose)
        position, heading = tolerance(DIDI, figure)
        within = abs(error.theta_deg) < heading and abs(error.x_cm) < position
        assert within or local.corrections == DIDI.movementor.max_moves


def test_movementor_gives_up_after_its_bound_and_the_drive_model_says_so() -> None:
    strict = msgspec.structs.replace(DIDI, movementor=MoveMentorSettings(max_moves=1, tolerance_cm=0.001))
    navigator = PathNavigator(strict, [Translate(50.0)])
    assert navigator.finished(Pose(48.0, 0.0, 0.0)) is None  # 2 cm short: one move
    move = navigator.current.figure
    assert isinstance(move, Translate) and move.distance_cm == pytest.approx(2.0)
    end = navigator.finished(Pose(1.5, 0.0, 0.0))  # still 0.5 cm short: the bound is reached
    assert end is not None and not end.within and end.corrections == 1
    assert end.residual.x_cm == pytest.approx(-0.5)
    assert navigator.done


def test_figure_correct_false_and_the_profile_turn_movementor_off() -> None:
    off = PathNavigator(DIDI, [Translate(50.0, correct=False)])
    end = off.finished(Pose(45.0, 0.0, 0.0))
    assert end is not None and end.corrections == 0 and end.within is False
    profile_off = msgspec.structs.replace(DIDI, movementor=MoveMentorSettings(enabled=False))
    assert PathNavigator(profile_off, [Translate(50.0)]).finished(Pose(45.0, 0.0, 0.0)) is not None
    forced = PathNavigator(profile_off, [Translate(50.0, correct=True)])
    assert forced.finished(Pose(45.0, 0.0, 0.0)) is None  # the figure's own word wins


def test_without_noise_the_closed_course_closes_in_odometry_within_the_quantisation() -> None:
    result = simulate(DIDI, COURSE, noise=False)
    end = result.odometry
    assert math.hypot(end.x_cm, end.y_cm) <= math.sqrt(2) * K.q_s_cm  # a tick along, a tick across
    assert abs(end.theta_deg - 360.0) <= K.q_theta_curve_deg
    truth = result.truth  # no noise: the robot is where its odometry says, to the quantisation
    assert math.hypot(truth.x_cm, truth.y_cm) <= 3 * K.q_s_cm


def test_the_seed_frame_lets_errors_carry_into_the_next_figure() -> None:
    # frame = "figure" (report 1.3.3): each figure from where the last ended; the course then does
    # not close, in odometry either, where the path frame closes it (test above)
    seed_rule = simulate(DIDI, COURSE, noise=False, controller="lejon2006", correct=False, frame="figure")
    path_rule = simulate(DIDI, COURSE, noise=False, controller="lejon2006", correct=False, frame="path")
    gap = math.hypot(seed_rule.odometry.x_cm, seed_rule.odometry.y_cm)
    assert gap > math.hypot(path_rule.odometry.x_cm, path_rule.odometry.y_cm)


@pytest.mark.parametrize("goal", [Goto(50.0, 30.0), Goto(-40.0, 20.0, -90.0), Goto(0.0, -60.0, 0.0)])
def test_goto_reaches_its_pose_without_noise(goal: Goto) -> None:
    result = simulate(DIDI, [Translate(20.0), goal], noise=False)
    end = result.odometry
    assert math.hypot(end.x_cm - goal.x_cm, end.y_cm - goal.y_cm) <= 2 * K.q_s_cm
    if goal.theta_deg is not None:
        wrapped = (end.theta_deg - goal.theta_deg + 180.0) % 360.0 - 180.0
        assert abs(wrapped) <= K.q_theta_curve_deg
    assert math.hypot(result.truth.x_cm - goal.x_cm, result.truth.y_cm - goal.y_cm) <= 4 * K.q_s_cm


@pytest.mark.parametrize(
    "figure", [Curve(50.0, 90.0, power=7), Curve(30.0, 180.0, power=4), Rotate(90.0, power=5)]
)
def test_without_noise_a_right_figure_ends_as_the_mirror_of_the_left_one(figure: Curve | Rotate) -> None:
    # the robot without noise is symmetric, so the controller must be too: a right curve is a left
    # one mirrored with the wheels swapped (each wheel's observed speed and carry included)
    mirrored = msgspec.structs.replace(figure, angle_deg=-figure.angle_deg)
    left = simulate(DIDI, [figure], noise=False, correct=False).figures[0]
    right = simulate(DIDI, [mirrored], noise=False, correct=False).figures[0]
    assert (right.ticks.left, right.ticks.right) == (left.ticks.right, left.ticks.left)
    for a, b in ((left.truth, right.truth), (left.odometry, right.odometry)):
        assert (b.x_cm, b.y_cm, b.theta_deg) == pytest.approx((a.x_cm, -a.y_cm, -a.theta_deg), abs=1e-9)
