"""SteererCore: phases, idle answers, tick conversion, stop at the target ticks, pause/resume."""

from __future__ import annotations

import math

import msgspec
import pytest

from lejon_bus.figures import plan
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.figures import Curve, Figure, Rotate, Translate
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, SensorSample
from schemas.steer import SteeringFinished
from services.rcx_sim.core import RcxSimCore
from services.steerer.core import Phase, SteererBusy, SteererCore, SteererStateError, SteerStep

DIDI = msgspec.structs.replace(load_profile("didi"), controller="lejon2006")
"""These tests pin the 2006 report's Steerer (3.3.2): its target-tick stop and its drift PID; the
lejon controller has its own tests (tests/steerer/test_lejon_controller.py)."""


def sample(seq: int, left: int = 0, right: int = 0) -> SensorSample:
    return SensorSample(seq, seq * 100.0, left, right)


def test_idle_answers_keep_the_sample_and_change_nothing() -> None:
    steerer = SteererCore(DIDI)
    step = steerer.on_sample(sample(7))
    assert step.command.idle and step.command.seq == 7
    assert [m.mode for m in step.command.motors] == ["float", "float"]
    assert step.odometry is None and step.finished is None
    steerer.setup("c", 0, plan(Translate(10), DIDI))
    assert steerer.active == ("c", 0)
    assert steerer.on_sample(sample(8, -3, -3)).command.idle  # set up, not moved: still idle
    steerer.move()
    first = steerer.on_sample(sample(8, -3, -3))  # the held sample, answered again after move
    assert not first.command.idle and first.command.seq == 8
    assert first.odometry is not None and first.odometry.time_base == 0
    assert first.odometry.ticks.left == 0  # the origin is the first moving sample, not seq 0
    assert [(m.mode, m.power) for m in first.command.motors] == [("forward", 7), ("forward", 7)]


def test_counts_backward_become_forward_travel() -> None:
    steerer = SteererCore(DIDI)  # DIDI: sensors count backward
    steerer.setup("c", 0, plan(Translate(100), DIDI))
    steerer.move()
    steerer.on_sample(sample(0, 0, 0))
    step = steerer.on_sample(sample(1, -6, -5))
    assert step.odometry is not None
    assert (step.odometry.ticks.left, step.odometry.ticks.right) == (6, 5)
    assert step.odometry.drift_error == pytest.approx(0 - (5 - 6))  # eq. 1.3.2: e = v_d* − (dT_r − dT_l)
    # ds = (6 + 5)/(2 TPC), TPC = 16 · 5/3 / (7π) = 1.21261 (eq. 1.2.6), taken along an arc of dθ = −1/(l TPC)
    tpc = 16 * 5 / 3 / (7 * math.pi)
    dtheta = -1 / (10.5 * tpc)
    assert step.odometry.pose.theta_deg == pytest.approx(math.degrees(dtheta))
    assert step.odometry.pose.x_cm == pytest.approx(
        5.5 / tpc * math.sin(dtheta / 2) / (dtheta / 2) * math.cos(dtheta / 2)
    )


def test_reversed_motors_turn_the_command_around() -> None:
    reversed_profile = msgspec.structs.replace(DIDI, motors_reversed=True)
    steerer = SteererCore(reversed_profile)
    steerer.setup("c", 0, plan(Translate(50), reversed_profile))
    steerer.move()
    step = steerer.on_sample(sample(0))
    assert [m.mode for m in step.command.motors] == ["backward", "backward"]


def test_phase_errors_are_typed() -> None:
    steerer = SteererCore(DIDI)
    with pytest.raises(SteererStateError):
        steerer.move()
    with pytest.raises(SteererStateError):
        steerer.pause()
    steerer.setup("c", 0, plan(Translate(50), DIDI))
    steerer.setup("c", 1, plan(Translate(40), DIDI))  # replacing a set-up figure is fine
    steerer.move()
    with pytest.raises(SteererBusy) as busy:
        steerer.setup("d", 0, plan(Translate(50), DIDI))
    assert busy.value.active == ("c", 1)
    steerer.pause()
    with pytest.raises(SteererBusy):
        steerer.setup("d", 0, plan(Translate(50), DIDI))


def test_cancel_brakes_and_drops_the_figure() -> None:
    steerer = SteererCore(DIDI)
    steerer.setup("c", 0, plan(Translate(50), DIDI))
    steerer.move()
    steerer.on_sample(sample(0))
    steerer.cancel()
    assert steerer.active is None
    step = steerer.on_sample(sample(1, -5, -5))
    assert step.command.idle and [m.mode for m in step.command.motors] == ["stop", "stop"]
    with pytest.raises(SteererStateError):
        steerer.move()


def run(profile: DriveParameters, figure: Figure, seed: int = 0, noise: bool = False) -> list[SteerStep]:
    sim, steerer = RcxSimCore(profile, seed, noise), SteererCore(profile)
    steerer.setup("c", 0, plan(figure, profile))
    steerer.move()
    steps, s = [], sim.sample()
    for _ in range(1000):
        step = steerer.on_sample(s)
        assert step.command.seq == s.seq
        s = sim.step(step.command)
        steps.append(step)
        if step.finished:
            return steps
    raise AssertionError("figure did not finish")


@pytest.mark.parametrize("figure", [Translate(50, power=7), Rotate(-90, power=3), Curve(30, 90, power=6)])
def test_each_wheel_stops_at_its_target_and_the_coasting_is_counted(figure: Figure) -> None:
    steps = run(DIDI, figure)
    target = plan(figure, DIDI).target_ticks
    finished = [s for s in steps if s.finished]
    assert len(finished) == 1 and finished[0] is steps[-1]
    end = steps[-1].finished
    assert end is not None and steps[-1].odometry is not None
    # every command tells the brick the ticks each wheel has left, so it brakes on the target tick
    for step in steps[:-1]:
        assert step.odometry is not None and step.command.stop_after is not None
        travelled = step.odometry.ticks
        assert step.command.stop_after == WheelPair(
            max(target.left - abs(travelled.left), 0), max(target.right - abs(travelled.right), 0)
        )
    assert abs(end.ticks.left) >= target.left and abs(end.ticks.right) >= target.right
    coast = abs(end.ticks.left) - target.left + abs(end.ticks.right) - target.right
    # braked on the tick, the robot rolled on (less than a time base's ticks), and the odometry saw it
    assert 0 < coast <= 2 * DIDI.max_ticks_per_time_base
    assert steps[-2].odometry is not None and steps[-2].odometry.ticks == end.ticks  # at rest at the end
    assert end.pose == steps[-1].odometry.pose


def test_the_sample_stop_rule_brakes_on_the_first_sample_at_the_target() -> None:
    # The 2006 Steerer's timer: no stop_after; a wheel runs on until a sample shows it at its
    # target, so it ends up to one time base's ticks (plus its coasting) past.
    profile = msgspec.structs.replace(DIDI, stop="sample")
    figure = Translate(50, power=7)
    steps = run(profile, figure)
    target = plan(figure, profile).target_ticks
    assert all(s.command.stop_after is None for s in steps)
    for step in steps:
        assert step.odometry is not None
        at_target = step.odometry.ticks.left >= target.left
        assert (step.command.motors[0].mode == "stop") == at_target
    end = steps[-1].finished
    assert end is not None and target.left <= end.ticks.left <= target.left + 2 * DIDI.max_ticks_per_time_base


def test_finished_is_reported_once_then_idle() -> None:
    sim, steerer = RcxSimCore(DIDI, 0, False), SteererCore(DIDI)
    steerer.setup("c", 3, plan(Rotate(45), DIDI))
    steerer.move()
    s = sim.sample()
    finished = 0
    for _ in range(200):
        step = steerer.on_sample(s)
        finished += step.finished is not None
        if step.command.idle:
            break
        s = sim.step(step.command)
    assert finished == 1 and steerer.active is None


def drive_with_pause(profile: DriveParameters, figure: Figure, pause_at: int, float_steps: int) -> SteerStep:
    sim, steerer = RcxSimCore(profile, 0, False), SteererCore(profile)
    steerer.setup("c", 0, plan(figure, profile))
    steerer.move()
    s = sim.sample()
    for k in range(2000):
        if k == pause_at:
            steerer.pause()
            for _ in range(float_steps):  # realtime: the RCX keeps stepping while the motors float
                idle = steerer.on_sample(s)
                assert idle.command.idle and idle.odometry is None
                s = sim.step(idle.command)
            steerer.move()
        step = steerer.on_sample(s)
        s = sim.step(step.command)
        if step.finished:
            return step
    raise AssertionError("figure did not finish")


PAUSES = [(0.25, 5), (0.45, 12), (0.6, 1)]
"""(when, as a share of the uninterrupted figure's samples; time bases the robot floats)."""


def ends_within_one_tick(
    figure: Figure, when: float, float_steps: int
) -> tuple[SteeringFinished, SteeringFinished]:
    plain = drive_with_pause(DIDI, figure, -1, 0).finished
    assert plain is not None
    pause_at = round(when * plain.time_base)
    lockstep = drive_with_pause(DIDI, figure, pause_at, 0).finished  # the RCX holds the sample
    floating = drive_with_pause(DIDI, figure, pause_at, float_steps).finished  # it coasts, floating
    assert lockstep is not None and floating is not None
    assert lockstep == msgspec.structs.replace(plain, seq=lockstep.seq)  # as if never paused
    # Floating, the robot coasts while paused; the remaining ticks are kept and the brick brakes
    # each wheel on its target tick, so the wheels end within one tick.
    target = plan(figure, DIDI).target_ticks
    assert abs(floating.ticks.left) >= target.left and abs(floating.ticks.right) >= target.right
    assert abs(floating.ticks.left - plain.ticks.left) <= 1
    assert abs(floating.ticks.right - plain.ticks.right) <= 1
    return plain, floating


@pytest.mark.parametrize("figure", [Translate(100, power=5), Rotate(360, power=7), Rotate(-90, power=2)])
@pytest.mark.parametrize(("when", "float_steps"), PAUSES)
def test_pause_then_resume_ends_where_the_uninterrupted_figure_ends(
    figure: Figure, when: float, float_steps: int
) -> None:
    plain, floating = ends_within_one_tick(figure, when, float_steps)
    k = Constants.of(DIDI)
    assert (
        math.dist((floating.pose.x_cm, floating.pose.y_cm), (plain.pose.x_cm, plain.pose.y_cm))
        <= 2 * k.q_s_cm
    )
    assert abs(floating.pose.theta_deg - plain.pose.theta_deg) <= k.q_theta_rotate_deg


@pytest.mark.parametrize(("when", "float_steps"), PAUSES)
def test_a_paused_curve_ends_on_its_target_ticks(when: float, float_steps: int) -> None:
    # Both wheels end within one tick; the path between does not: the 2006 report's controller holds a
    # drift *per time base*, and while the motors float the wheels coast off the curve's ratio.
    ends_within_one_tick(Curve(40, 120, power=6), when, float_steps)


@pytest.mark.parametrize("figure", [Translate(30, power=7), Rotate(180, power=7)])
def test_a_pause_anywhere_ends_on_target_and_never_past_the_uninterrupted_end(figure: Figure) -> None:
    # Near its end a paused wheel coasts into its target while floating and is braked there at
    # a crawl: it ends on the target tick, short of the uninterrupted end by that end's coasting.
    plain = drive_with_pause(DIDI, figure, -1, 0).finished
    assert plain is not None
    target = plan(figure, DIDI).target_ticks
    for pause_at in range(1, plain.time_base):
        floating = drive_with_pause(DIDI, figure, pause_at, 3).finished
        assert floating is not None
        assert target.left <= abs(floating.ticks.left) <= abs(plain.ticks.left) + 1
        assert target.right <= abs(floating.ticks.right) <= abs(plain.ticks.right) + 1


def test_idle_commands_never_step_the_lockstep_loop() -> None:
    steerer = SteererCore(DIDI)
    cmd = steerer.on_sample(sample(0)).command
    assert isinstance(cmd, MotorCommand) and cmd.idle


def test_the_lejon_controller_refuses_a_setup_without_its_leg_reference() -> None:
    steerer = SteererCore(load_profile("didi"))  # the shipped default: lejon
    bare = msgspec.structs.replace(plan(Translate(50.0), DIDI), reference=None)  # an old client's
    with pytest.raises(SteererStateError, match=r"params\.reference is missing"):
        steerer.setup("old", 0, bare)
    assert steerer.phase is Phase.IDLE and steerer.active is None  # nothing armed
    steerer.setup("new", 0, plan(Translate(50.0), DIDI))  # plan() carries the reference
    assert steerer.phase is Phase.SETUP
