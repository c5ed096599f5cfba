"""Coast: the ticks driven after a lost steerer's last odometry, from the RCX's cumulative counts."""

import math

import pytest

from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.drive import SubmitPath
from schemas.figures import Translate
from schemas.rcx import SensorSample
from schemas.steer import SteerOdometry
from services.drive_model.coast import GIVE_UP_SAMPLES, STILL_SAMPLES, Coast
from services.drive_model.core import DriveModelCore
from services.drive_model.loss import loss_bound_cm

DIDI = load_profile("didi")  # its sensors count backward


def odometry(seq: int, count: int | None = None, epoch: int = 5) -> SteerOdometry:
    """The odometry of sample `seq`, whose raw counts were `count` on both wheels (None: unknown)."""
    counts = None if count is None else WheelPair(count, count)
    return SteerOdometry(seq, "a", 0, seq, Pose(10.0), WheelPair(12, 12), 0.0, counts, epoch)


def test_the_ticks_after_the_last_odometry_become_a_pose_once_the_robot_stands() -> None:
    coast = Coast(DIDI)
    coast.odometry(odometry(1, -6))
    coast.odometry(odometry(2, -12))
    assert not coast.accounting  # no samples wanted while the steerer runs
    assert coast.lost() and coast.accounting
    increment = None
    for seq, count in enumerate((-18, -21, -21, -21, -21), start=3):  # drove 6, coasted 3, stands
        increment = coast.sample(SensorSample(seq, seq * 100.0, count, count, epoch=5))
        if increment is not None:
            break
    assert increment is not None and seq == 3 + 1 + STILL_SAMPLES
    assert increment.x_cm == pytest.approx(9 / Constants.of(DIDI).tpc)  # 9 ticks straight on
    assert increment.y_cm == pytest.approx(0.0) and increment.theta_deg == pytest.approx(0.0)
    assert not coast.accounting  # done: the samples are no longer wanted
    assert coast.sample(SensorSample(9, 900.0, -21, -21, epoch=5)) is None  # said once


def test_a_turn_after_the_last_odometry_is_the_steerers_odometry_of_its_ticks() -> None:
    coast = Coast(DIDI)
    coast.odometry(SteerOdometry(4, "a", 0, 4, Pose(), WheelPair(0, 0), 0.0, WheelPair(-100, -40), 5))
    assert coast.lost()
    samples = [(-100, -40), (-103, -40), (-103, -40), (-103, -40), (-103, -40)]  # the left wheel 3 on
    increments = [
        coast.sample(SensorSample(5 + i, 0.0, left, right, epoch=5))
        for i, (left, right) in enumerate(samples)
    ]
    assert increments[:-1] == [None] * (len(samples) - 1)
    increment = increments[-1]
    assert increment is not None
    constants = Constants.of(DIDI)
    assert constants.left_scale == constants.right_scale == 1.0
    dtheta = -3 / (
        constants.axle_cm * constants.tpc
    )  # the 2006 report's 1.3.2: (dT_r - dT_l)/(l TPC), left +3
    ds = 3 / (2 * constants.tpc)  # (dT_r + dT_l)/(2 TPC)
    assert increment.theta_deg == pytest.approx(math.degrees(dtheta))
    chord = 2 * ds / dtheta * math.sin(dtheta / 2)  # an arc of length ds turning by dtheta
    assert math.hypot(increment.x_cm, increment.y_cm) == pytest.approx(abs(chord))


def test_samples_up_to_the_odometrys_own_do_not_count_as_standing() -> None:
    coast = Coast(DIDI)
    coast.odometry(odometry(7, -12))
    assert coast.lost()
    for seq in (5, 6, 7, 7, 7):  # older samples, the odometry's own republished (lockstep)
        assert coast.sample(SensorSample(seq, seq * 100.0, -12, -12, epoch=5)) is None
    assert coast.accounting
    results = [coast.sample(SensorSample(seq, seq * 100.0, -12, -12, epoch=5)) for seq in (8, 9, 10)]
    assert results == [None, None, Pose()]  # stood since the odometry: nothing driven


def test_a_restarted_rcx_or_a_new_figure_ends_the_accounting() -> None:
    coast = Coast(DIDI)
    coast.odometry(odometry(1, -6))
    assert coast.lost()
    for seq in range(4):  # a new boot epoch: its counts say nothing about the old ones
        assert coast.sample(SensorSample(seq, seq * 100.0, 0, 0, epoch=6)) is None
    assert not coast.accounting
    coast.odometry(odometry(3, -18))
    assert coast.lost() and coast.accounting
    coast.cancel()
    assert not coast.accounting
    assert not Coast(DIDI).lost()  # no odometry yet: nothing to count from
    unknown = Coast(DIDI)
    unknown.odometry(odometry(3))  # an odometry without its sample's counts (an older steerer)
    assert not unknown.lost() and not unknown.accounting


def test_the_accounting_gives_up_on_a_robot_that_never_stands() -> None:
    coast = Coast(DIDI)
    coast.odometry(odometry(0, 0))
    assert coast.lost()
    for seq in range(1, GIVE_UP_SAMPLES + 2):
        assert coast.sample(SensorSample(seq, seq * 100.0, -seq, -seq, epoch=5)) is None
    assert not coast.accounting


def test_the_core_takes_the_increment_only_while_nothing_runs() -> None:
    core = DriveModelCore(DIDI)
    core.on_presence(steerer=True, rcx=True)
    core.submit(SubmitPath([Translate(100.0)], "a"))
    assert not core.account(Pose(5.0))  # running: too late / too early
    core.on_odometry(odometry(1, -6))
    core.on_presence(steerer=False, rcx=True)
    assert core.drive_state().pose_uncertainty_cm == pytest.approx(loss_bound_cm(DIDI))
    assert core.account(Pose(5.0))
    state = core.drive_state()
    assert state.pose == Pose(15.0) and state.pose_uncertainty_cm == 0.0 and not state.pose_uncertain
    assert not core.account(Pose(5.0))  # once
