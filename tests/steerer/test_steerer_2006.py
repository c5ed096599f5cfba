"""The 2006 Steerer's reading (`[steerer2006]`): hand-computed cases of each rule."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from lejon_bus.figures import plan
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.figures import Curve, Figure, Translate
from schemas.profile import Steerer2006
from schemas.steer import SteeringParameters
from services.calibration.calibrate import CurveCell
from services.codes import FLOAT, FORWARD, STOP
from services.harness.lockstep import sample_profile, simulate
from services.steerer.controllers.drift import Lejon2006, linear_gain, make_controller
from services.steerer.engine import FigureArrays, SteererEngine, highest_tie_levels, levels_setpoint

DIDI = msgspec.structs.replace(load_profile("didi"), stop="sample")
READING = load_profile("didi2006").steerer2006


def _engine(reading: Steerer2006, params: SteeringParameters) -> SteererEngine:
    engine = SteererEngine(DIDI, 1)
    engine.start(FigureArrays.of([params]), Lejon2006(DIDI.pid, linear_gain(DIDI), reading))
    return engine


def _step(engine: SteererEngine, left: int, right: int) -> tuple[list[int], list[int], bool]:
    raw = -np.array([[left, right]], dtype=np.int64)  # DIDI's sensors count backward
    out = engine.step(raw, np.ones(1, dtype=np.bool_))
    return out.mode[0].tolist(), out.power[0].tolist(), bool(out.finished[0])


def test_didi2006_is_didi_with_the_reading() -> None:
    didi, reading = load_profile("didi"), load_profile("didi2006")
    assert msgspec.structs.replace(reading, name="didi", steerer2006=Steerer2006()) == didi
    assert Steerer2006("first", "clamp", "highest", "seed", 40) == READING
    assert make_controller(reading, "lejon2006").reading == READING  # type: ignore[union-attr]


def test_a_p0_curve_sets_both_wheels_to_the_lowest_level() -> None:
    # R = 50, l = 10.5: α = 0.105, v_l = 1 · 0.895/1.105 = 0.81 tick/time base; the nearest level
    # is P0 (speed 1), the outer's own: both wheels P0, v_d* = 0.19. Targets: π/4 · 44.75 · TPC =
    # 42.6 → 43 (inner), π/4 · 55.25 · TPC = 52.6 → 53 (outer).
    params = plan(Curve(50, 45, power=0), DIDI)
    assert (params.power.left, params.power.right) == (0, 0)
    assert params.drift_setpoint == pytest.approx(1 - 0.895 / 1.105)
    assert (params.target_ticks.left, params.target_ticks.right) == (43, 53)


def test_the_highest_level_of_the_nearest_speed_below_p_max() -> None:
    # P7: v_l = 6 · 0.81 = 4.86, nearest speed 5 at P2 and P3 → P3 (left curve; mirrored right)
    levels = np.array([[2, 7], [7, 2], [2, 3], [1, 1], [5, 5]], dtype=np.int64)
    assert highest_tie_levels(levels, DIDI).tolist() == [[3, 7], [7, 3], [2, 3], [1, 1], [5, 5]]


def test_first_wheel_at_its_target_stops_both_motors() -> None:
    params = SteeringParameters(WheelPair(10, 20), WheelPair(1, 1), WheelPair(3, 7), 1.0)
    first, each = _engine(READING, params), _engine(Steerer2006(), params)
    for engine in (first, each):
        _step(engine, 0, 0)
        _step(engine, 5, 8)
    assert _step(first, 10, 16) == ([STOP, STOP], [0, 0], False)
    mode, _, _ = _step(each, 10, 16)
    assert mode == [STOP, FORWARD]  # `each`: the right goes on to its own 20
    assert _step(first, 11, 17) == ([STOP, STOP], [0, 0], False)  # coasting belongs to the figure
    assert _step(first, 11, 17)[2]  # finished: both braked, no tick change


def test_a_level_below_p0_is_clamped_not_floated() -> None:
    # P0 curve, second sample with no drift: e = 0.19, u = (1.56 + 0.48 + 0.8) · 0.19 = 0.54,
    # dP = K_r u = 1.4 · 0.54 = 0.75 → 1: brake the left (inner) from P0 to −1.
    params = plan(Curve(50, 45, power=0), DIDI)
    clamp, floated = _engine(READING, params), _engine(Steerer2006(), params)
    for engine in (clamp, floated):
        _step(engine, 0, 0)
    assert _step(clamp, 1, 1)[:2] == ([FORWARD, FORWARD], [0, 0])  # LeJOS still turns at 0
    assert _step(floated, 1, 1)[:2] == ([FLOAT, FORWARD], [0, 0])


def test_the_seed_odometry_takes_the_heading_after_the_step() -> None:
    params = SteeringParameters(WheelPair(100, 100), WheelPair(1, 1), WheelPair(7, 7), 0.0)
    engine = _engine(READING, params)
    _step(engine, 0, 0)
    _step(engine, 0, 2)
    k = Constants.of(DIDI)
    ds, dtheta = 1.0 / k.tpc, 2.0 / (k.axle_cm * k.tpc)
    assert (float(engine.pose.x[0]), float(engine.pose.y[0])) == pytest.approx(
        (ds * math.cos(dtheta), ds * math.sin(dtheta))
    )


def test_the_lejos_timer_lengthens_the_simulated_sample_under_lejon2006_only() -> None:
    didi2006 = load_profile("didi2006")
    assert sample_profile(didi2006, "lejon2006").time_base_ms == 140
    assert sample_profile(didi2006, "lejon").time_base_ms == 100
    assert sample_profile(DIDI, "lejon2006").time_base_ms == 100


def test_the_lejon_controller_ignores_the_reading() -> None:
    figures: list[Figure] = [Curve(50, 90, power=5), Translate(50, power=3)]
    ours = simulate(load_profile("didi"), figures, controller="lejon", seed=3)
    same = simulate(load_profile("didi2006"), figures, controller="lejon", seed=3)
    assert same.truth == ours.truth and same.ticks == ours.ticks


def test_a_curve_cell_is_within_when_all_six_values_are() -> None:
    seed = (41.0, 18.4, 51.0)
    inside = CurveCell(7, 45, seed, seed, (47.0, 12.4, 63.0), (35.0, 24.4, 39.0))
    assert inside.within()
    assert not CurveCell(7, 45, seed, seed, (47.1, 18.4, 51.0), seed).within()
    assert not CurveCell(7, 45, seed, seed, seed, (41.0, 18.4, 63.1)).within()


def test_the_levels_setpoint_is_the_difference_of_the_set_up_speeds() -> None:
    # DIDI's vector (1, 3, 5, 5, 6, 6, 6, 6): P3/P7 left curve 6 − 5 = 1, P0/P0 0, P7/P3 −1,
    # P5/P5 (TRANSLATE) 0, P1/P4 6 − 3 = 3
    base = np.array([[3, 7], [0, 0], [7, 3], [5, 5], [1, 4]], dtype=np.int64)
    assert levels_setpoint(base, DIDI).tolist() == [1.0, 0.0, -1.0, 0.0, 3.0]


def test_the_engine_steers_a_curve_to_the_levels_setpoint() -> None:
    # P7, R = 50: inner P2 (lowest of speed 5) raised to P3 by the tie, v_d* = 6 − 5 = 1 instead
    # of the ideal 6 · (1 − 0.895/1.105) = 1.14; at P0 both wheels P0: v_d* = 0 instead of 0.19
    levels = msgspec.structs.replace(READING, setpoint="levels")
    p7, p0 = plan(Curve(50, 45, power=7), DIDI), plan(Curve(50, 45, power=0), DIDI)
    assert p7.drift_setpoint == pytest.approx(1.14027, abs=1e-5)
    assert float(_engine(levels, p7).figure.setpoint[0]) == 1.0
    assert float(_engine(levels, p0).figure.setpoint[0]) == 0.0
    assert float(_engine(READING, p7).figure.setpoint[0]) == pytest.approx(1.14027, abs=1e-5)
    # the second sample with no drift: e = 0 at P0, no offset, both wheels stay at P0
    engine = _engine(levels, p0)
    _step(engine, 0, 0)
    assert _step(engine, 1, 1)[:2] == ([FORWARD, FORWARD], [0, 0])
    assert float(engine.error[0]) == 0.0


def test_the_reference_wheel_ends_the_figure() -> None:
    # v_d* = 1 > 0: the left is regulated, the right (outer) is the reference: the left passes its
    # 10 and runs on, both brake when the right shows its 20
    reading = msgspec.structs.replace(READING, figure_end="reference")
    params = SteeringParameters(WheelPair(10, 20), WheelPair(1, 1), WheelPair(3, 7), 1.0)
    engine = _engine(reading, params)
    _step(engine, 0, 0)
    _step(engine, 5, 8)
    assert _step(engine, 10, 16)[0] == [FORWARD, FORWARD]
    assert _step(engine, 14, 19)[0] == [FORWARD, FORWARD]
    assert _step(engine, 17, 21) == ([STOP, STOP], [0, 0], False)
    assert _step(engine, 17, 21)[2]
    # v_d* = −1: a right curve, the left (outer) is the reference
    right = _engine(reading, SteeringParameters(WheelPair(20, 10), WheelPair(1, 1), WheelPair(7, 3), -1.0))
    _step(right, 0, 0)
    assert _step(right, 16, 10)[0] == [FORWARD, FORWARD]
    assert _step(right, 20, 13)[0] == [STOP, STOP]


def _tick_stop_after(reading: Steerer2006, params: SteeringParameters) -> list[int]:
    """The brick's limits of each wheel on the first sample under the tick stop rule."""
    tick = SteererEngine(msgspec.structs.replace(DIDI, stop="tick"), 1)
    tick.start(FigureArrays.of([params]), Lejon2006(DIDI.pid, linear_gain(DIDI), reading))
    out = tick.step(np.zeros((1, 2), dtype=np.int64), np.ones(1, dtype=np.bool_))
    stop_after: list[int] = out.stop_after[0].tolist()
    return stop_after


def test_a_translate_ends_on_the_right_wheel_under_the_reference_rule() -> None:
    # v_d* = 0: Algorithm 1 regulates the left; the right's 100 ends the figure. Under the tick
    # rule the brick brakes the right on its tick, the left gets no limit
    reading = msgspec.structs.replace(READING, figure_end="reference")
    params = SteeringParameters(WheelPair(100, 100), WheelPair(1, 1), WheelPair(5, 5), 0.0)
    engine = _engine(reading, params)
    _step(engine, 0, 0)
    assert _step(engine, 100, 98)[0] == [FORWARD, FORWARD]
    assert _step(engine, 102, 100)[0] == [STOP, STOP]
    assert _tick_stop_after(reading, params) == [-1, 100]


def test_the_summed_ticks_end_the_figure_under_the_sum_rule() -> None:
    # targets 10 + 20 = 30: at (11, 17) the left is past its 10 but the sum is 28, both run on;
    # at (13, 19) the sum is 32: both brake. Under the tick rule no wheel gets a brick limit
    reading = msgspec.structs.replace(READING, figure_end="sum")
    params = SteeringParameters(WheelPair(10, 20), WheelPair(1, 1), WheelPair(3, 7), 1.0)
    engine = _engine(reading, params)
    _step(engine, 0, 0)
    assert _step(engine, 11, 17)[0] == [FORWARD, FORWARD]
    assert _step(engine, 13, 19) == ([STOP, STOP], [0, 0], False)
    assert _tick_stop_after(reading, params) == [-1, -1]
