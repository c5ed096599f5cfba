"""Coast: the ticks driven after a lost steerer's last odometry, from the RCX's cumulative counts."""

import pytest

from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.drive import SubmitPath
from schemas.figures import Translate
from schemas.rcx import SensorSample
from schemas.steer import SteerOdometry
from services.drive_model.coast import STILL_SAMPLES, Coast
from services.drive_model.core import DriveModelCore
from services.drive_model.loss import loss_bound_cm

DIDI = load_profile("didi")  # its sensors count backward


def odometry(seq: int) -> SteerOdometry:
    return SteerOdometry(seq, "a", 0, seq, Pose(10.0), WheelPair(12, 12), 0.0)


def test_the_ticks_after_the_last_odometry_become_a_pose_once_the_robot_stands() -> None:
    coast = Coast(DIDI)
    for seq, count in enumerate((0, -6, -12)):
        assert coast.sample(SensorSample(seq, seq * 100.0, count, count, epoch=5)) is None
    coast.odometry(odometry(2))
    assert coast.lost()
    increment = None
    for seq, count in enumerate((-18, -21, -21, -21, -21), start=3):  # drove 6, coasted 3, stands
        increment = coast.sample(SensorSample(seq, seq * 100.0, count, count, epoch=5))
        if increment is not None:
            break
    assert increment is not None and seq == 3 + 1 + STILL_SAMPLES
    assert increment.x_cm == pytest.approx(9 / Constants.of(DIDI).tpc)  # 9 ticks straight on
    assert increment.y_cm == pytest.approx(0.0) and increment.theta_deg == pytest.approx(0.0)
    assert coast.sample(SensorSample(9, 900.0, -21, -21, epoch=5)) is None  # said once


def test_a_restarted_rcx_or_a_new_figure_ends_the_accounting() -> None:
    coast = Coast(DIDI)
    coast.sample(SensorSample(1, 100.0, -6, -6, epoch=5))
    coast.odometry(odometry(1))
    assert coast.lost()
    for seq in range(4):  # a new boot epoch: its counts say nothing about the old ones
        assert coast.sample(SensorSample(seq, seq * 100.0, 0, 0, epoch=6)) is None
    assert not coast.accounting
    coast.odometry(odometry(3))
    assert coast.lost() and coast.accounting
    coast.cancel()
    assert not coast.accounting
    assert not Coast(DIDI).lost()  # no odometry yet: nothing to count from


def test_the_core_takes_the_increment_only_while_nothing_runs() -> None:
    core = DriveModelCore(DIDI)
    core.on_presence(steerer=True, rcx=True)
    core.submit(SubmitPath([Translate(100.0)], "a"))
    assert not core.account(Pose(5.0))  # running: too late / too early
    core.on_odometry(odometry(1))
    core.on_presence(steerer=False, rcx=True)
    assert core.drive_state().pose_uncertainty_cm == pytest.approx(loss_bound_cm(DIDI))
    assert core.account(Pose(5.0))
    state = core.drive_state()
    assert state.pose == Pose(15.0) and state.pose_uncertainty_cm == 0.0 and not state.pose_uncertain
    assert not core.account(Pose(5.0))  # once
