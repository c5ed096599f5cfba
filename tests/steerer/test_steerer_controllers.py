"""The drift PID (eq. 1.2.12), the gains K_r and Algorithm 1 against hand-computed steps."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.steer import SteeringParameters
from services.codes import FLOAT, FORWARD, STOP
from services.rcx_sim.physics import ppt1_speed
from services.steerer.actuation import (
    algorithm1,
    ddd_levels,
    ddd_secondary,
    signed_to_outputs,
)
from services.steerer.controllers.drift import (
    CONCEPT_PID,
    Lejon2006,
    OpenLoop,
    PidState,
    Ppt1Controller,
    linear_gain,
    make_controller,
    pid_step,
    ppt1_gain,
)

DIDI = load_profile("didi")
ALL = np.ones(1, dtype=np.bool_)


def test_pid_steps_by_hand() -> None:
    # DIDI {1.56, 0.48, 0.8}; e(0) = 0, then e = 1, −2, 0.
    state = PidState.zeros(1)
    u1 = pid_step(DIDI.pid, np.array([1.0]), state, ALL)
    assert u1[0] == pytest.approx(1.56 * 1 + 0.48 * 1 + 0.8 * 1)  # 2.84
    u2 = pid_step(DIDI.pid, np.array([-2.0]), state, ALL)
    assert u2[0] == pytest.approx(1.56 * -2 + 0.48 * -1 + 0.8 * -3)  # −6.0
    u3 = pid_step(DIDI.pid, np.array([0.0]), state, ALL)
    assert u3[0] == pytest.approx(0 + 0.48 * -1 + 0.8 * 2)  # 1.12
    assert state.integral[0] == -1.0 and state.previous[0] == 0.0


def test_pid_memory_is_frozen_outside_the_mask() -> None:
    state = PidState.zeros(2)
    pid_step(DIDI.pid, np.array([1.0, 1.0]), state, np.array([True, False]))
    assert state.integral.tolist() == [1.0, 0.0]
    assert state.previous.tolist() == [1.0, 0.0]


def test_lejon2006_uses_the_linear_plant_of_the_velocity_vector() -> None:
    # {1,3,5,5,6,6,6,6}: 7 levels over 5 ticks per time base → K_r = 1.4
    assert linear_gain(DIDI) == pytest.approx(1.4)
    ctrl = make_controller(DIDI, "lejon2006")
    assert isinstance(ctrl, Lejon2006)
    dp = ctrl.offset(np.array([1.0]), PidState.zeros(1), np.array([4.0]), ALL)
    assert dp[0] == pytest.approx(1.4 * 2.84)  # 3.976


def test_the_linear_plant_spans_the_levels_above_the_lowest_over_the_vectors_ends() -> None:
    # levels 2..7 over 1..9 ticks per time base: K_r = 5 / 8; a vector under one tick, and a flat one
    levels = msgspec.structs.replace(
        DIDI, power_min=2, power_max=7, velocity_vector=[1.0, 3.0, 5.0, 6.0, 8.0, 9.0]
    )
    assert linear_gain(levels) == pytest.approx(0.625)
    slow = msgspec.structs.replace(levels, velocity_vector=[0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert linear_gain(slow) == pytest.approx(10.0)
    flat = msgspec.structs.replace(levels, velocity_vector=[4.0] * 6)
    assert linear_gain(flat) == 1.0  # no plant to invert: the offset passes through


def test_ppt1_gain_by_hand() -> None:
    # K_s = 15.3 per 200 ms = 7.65 per 100 ms; K_r0 = T_1 / (K_s (1 − T_v/T_1)) = 0.27045
    k_r0 = 1.7371 / (7.65 * (1 - 0.2786 / 1.7371))
    assert k_r0 == pytest.approx(0.27045, abs=1e-5)
    gains = ppt1_gain(DIDI, np.array([0.0, 4.0]))
    assert gains[0] == pytest.approx(0.27045, abs=1e-5)
    assert gains[1] == pytest.approx(0.27045 * math.exp(4 / 1.7371), rel=1e-4)  # 2.7046
    ctrl = make_controller(DIDI, "ppt1")
    assert isinstance(ctrl, Ppt1Controller) and ctrl.pid == CONCEPT_PID
    dp = ctrl.offset(np.array([1.0]), PidState.zeros(1), np.array([0.0]), ALL)
    assert dp[0] == pytest.approx(0.27045 * (1.0 + 0.57 + 0.15), abs=1e-4)


@given(st.floats(min_value=0.0, max_value=7.0))
def test_ppt1_gain_inverts_the_slope_of_the_plant(p: float) -> None:
    h = 1e-5
    per_tb = 100 / 1000  # ticks per second → per 100 ms time base
    slope = (ppt1_speed(DIDI, p + h) - ppt1_speed(DIDI, p - h)) / (2 * h) * per_tb
    assert ppt1_gain(DIDI, np.array([p]))[0] == pytest.approx(1.0 / slope, rel=1e-5)


def test_open_loop_never_steers() -> None:
    ctrl = make_controller(DIDI, "open-loop")
    assert isinstance(ctrl, OpenLoop)
    assert ctrl.offset(np.array([5.0]), PidState.zeros(1), np.array([7.0]), ALL)[0] == 0.0


def test_algorithm1_regulates_the_left_wheel_for_a_straight_line() -> None:
    base = np.array([[4, 4], [4, 4], [4, 4]])
    dp = np.array([3.976, -8.4, 0.5])
    out = algorithm1(base, np.zeros(3), dp, DIDI)
    # dP > 0: brake the left by 4; dP < 0: accelerate it (saturates at 7); 0.5 rounds away → 1
    assert out.tolist() == [[0, 4], [7, 4], [3, 4]]


def test_algorithm1_regulates_the_inner_right_wheel_of_a_right_curve() -> None:
    base = np.array([[7, 3], [7, 3], [7, 3]])
    out = algorithm1(base, np.full(3, -2.0), np.array([1.6, -2.5, -9.0]), DIDI)
    # dP > 0: the right is too slow → accelerate it; dP < 0: brake it; below level 0 → −1 (floats)
    assert out.tolist() == [[7, 5], [7, 0], [7, -1]]


def test_ddd_levels_split_translation_and_rotation() -> None:
    translate = SteeringParameters(WheelPair(10, 10), WheelPair(1, 1), WheelPair(5, 5), 0.0)
    rotate = SteeringParameters(WheelPair(10, 10), WheelPair(-1, 1), WheelPair(3, 3), 0.0)
    assert ddd_levels(translate, DIDI) == (6, 0)  # primary at level 5 (signed 6), secondary braked
    assert ddd_levels(rotate, DIDI) == (0, 4)  # primary braked, secondary at level 3 forward (left turn)
    levels = ddd_secondary(np.array([[6, 0]]), np.array([1.4]), DIDI)
    assert levels.tolist() == [[6, 1]]
    mode, power = signed_to_outputs(np.array([[6, 0], [0, -1]]), DIDI)
    assert mode.tolist()[0] == [FORWARD, STOP] and power.tolist()[0] == [5, 0]
    assert power.tolist()[1] == [0, 0] and mode.tolist()[1][1] != FLOAT
