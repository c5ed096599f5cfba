"""A UMBmark-corrected robot: each wheel's ticks weighted by its own diameter, by hand.

After a UMBmark the profile gives per-wheel diameters: the odometry weights each wheel's ticks by
its diameter over the nominal one (the 2006 report's 1.3.2 with per-wheel TPC), and a TRANSLATE plans each
wheel its own ticks and a drift setpoint (eq. 1.3.2's v_d*) at which the smaller wheel leads.
"""

from __future__ import annotations

import math

import msgspec
import pytest

from lejon_bus.figures import plan, velocity
from lejon_bus.kinematics import Constants
from lejon_bus.odometry import OdometryMethod, PoseArrays, increments, odometry_step
from lejon_bus.profile import load_profile
from schemas.figures import Rotate, Translate

DIDI = load_profile("didi")
D = DIDI.wheel_diameter_cm
SMALL_RIGHT = msgspec.structs.replace(DIDI, wheel_diameter_left_cm=D * 1.01, wheel_diameter_right_cm=D * 0.98)
"""The left wheel 1 % larger than nominal, the right 2 % smaller."""
K = Constants.of(SMALL_RIGHT)
TPC = Constants.of(DIDI).tpc


def test_the_scales_are_each_wheels_diameter_over_the_nominal() -> None:
    assert (K.left_scale, K.right_scale) == pytest.approx((1.01, 0.98))
    assert (K.tpc_left, K.tpc_right) == pytest.approx((TPC / 1.01, TPC / 0.98))


def test_the_odometry_weights_each_wheels_ticks_by_its_own_scale() -> None:
    # 10 ticks on the left wheel (1.01 × nominal travel) and 10 on the right (0.98 ×):
    # ds = (10·1.01 + 10·0.98) / (2 TPC), dθ = (10·0.98 − 10·1.01) / (l TPC): a turn to the right
    ds, dtheta = increments(10.0, 10.0, K)
    assert float(ds) == pytest.approx(19.9 / (2 * TPC))
    assert float(dtheta) == pytest.approx(-0.3 / (K.axle_cm * TPC))
    # only the left wheel turns: its own travel, 7 · 1.01 / TPC, half of it the midpoint's
    ds, dtheta = increments(7.0, 0.0, K)
    assert float(ds) == pytest.approx(7 * 1.01 / (2 * TPC))
    assert float(dtheta) == pytest.approx(-7 * 1.01 / (K.axle_cm * TPC))
    pose = odometry_step(PoseArrays.zeros(), 0.0, 7.0, K, OdometryMethod.SEED)
    assert float(pose.theta) == pytest.approx(7 * 0.98 / (K.axle_cm * TPC))


def test_a_translate_plans_each_wheel_its_own_ticks_and_the_smaller_wheel_leads() -> None:
    params = plan(Translate(100.0, power=5), SMALL_RIGHT)
    left, right = 100 * TPC / 1.01, 100 * TPC / 0.98
    assert (params.target_ticks.left, params.target_ticks.right) == (round(left), round(right))
    # v_d* = v(P) (s_r − s_l) / mean(s): the right wheel, smaller, must count ahead of the left
    sl, sr = 1 / 1.01, 1 / 0.98
    assert params.drift_setpoint > 0
    assert params.drift_setpoint == pytest.approx(velocity(SMALL_RIGHT, 5) * (sr - sl) / ((sr + sl) / 2))
    mirrored = msgspec.structs.replace(
        DIDI, wheel_diameter_left_cm=D * 0.98, wheel_diameter_right_cm=D * 1.01
    )
    assert plan(Translate(100.0, power=5), mirrored).drift_setpoint == pytest.approx(-params.drift_setpoint)
    assert plan(Translate(100.0, power=5), DIDI).drift_setpoint == 0.0


def test_a_rotate_turns_each_wheel_its_own_ticks() -> None:
    params = plan(Rotate(90.0), SMALL_RIGHT)
    g = 90 * K.tpd
    assert (params.target_ticks.left, params.target_ticks.right) == (
        math.floor(g / 1.01 + 0.5),
        math.floor(g / 0.98 + 0.5),
    )
    assert params.drift_setpoint == 0.0
