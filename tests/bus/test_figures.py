"""Figures → steering parameters (tables 1.3–1.5, eq. 1.3.1) and target poses, DIDI by hand."""

import math

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import (
    compose,
    nearest_power,
    path_errors,
    plan,
    target_pose,
    wheel_speed_ratio,
)
from lejon_bus.navigation import path_target_poses
from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.figures import Curve, Figure, FigurePath, Rotate, Translate

DIDI = load_profile("didi")


def test_translate_100_cm() -> None:
    # table 1.3: G = d · TPC = 100 · 1.2126 = 121.26 → 121 ticks, both wheels forward at P_max
    p = plan(Translate(100.0, power=4), DIDI)
    assert p.target_ticks == WheelPair(121, 121)
    assert p.direction == WheelPair(1, 1)
    assert p.power == WheelPair(4, 4)
    assert p.drift_setpoint == 0.0


def test_translate_backwards_and_default_power() -> None:
    p = plan(Translate(-50.0), DIDI)
    assert p.target_ticks == WheelPair(61, 61)  # 60.63 → 61
    assert p.direction == WheelPair(-1, -1)
    assert p.power == WheelPair(7, 7)  # the profile's highest level


def test_rotate_left_90_is_ten_ticks_each_way() -> None:
    # table 1.4: G = θ · TPD = 90/9 = 10; left rotation: left wheel backwards
    p = plan(Rotate(90.0), DIDI)
    assert p.target_ticks == WheelPair(10, 10)
    assert p.direction == WheelPair(-1, 1)
    assert p.drift_setpoint == 0.0
    assert plan(Rotate(-45.0), DIDI).direction == WheelPair(1, -1)
    assert plan(Rotate(-45.0), DIDI).target_ticks == WheelPair(5, 5)


def test_curve_r50_90_left() -> None:
    # table 1.5: G_l = π(50 − 5.25)·90/180·TPC = 85.24 → 85, G_r = π(55.25)/2·TPC = 105.24 → 105
    # eq. 1.3.1: α = 10.5/100, v_l = v(7)·(1 − α)/(1 + α) = 6 · 0.895/1.105 = 4.8597
    # argmin_P |v(P) − 4.8597| over {1,3,5,5,6,6,6,6} → P = 2 (v = 5, the lowest on a tie)
    p = plan(Curve(50.0, 90.0, power=7), DIDI)
    assert p.target_ticks == WheelPair(85, 105)
    assert p.direction == WheelPair(1, 1)
    assert p.power == WheelPair(2, 7)
    assert p.drift_setpoint == pytest.approx(6 - 6 * 0.895 / 1.105)
    assert p.drift_setpoint == pytest.approx(1.14027, abs=1e-5)


def test_right_curve_mirrors_the_left() -> None:
    p = plan(Curve(50.0, -90.0, power=7), DIDI)
    assert p.target_ticks == WheelPair(105, 85)
    assert p.power == WheelPair(7, 2)
    assert p.drift_setpoint == pytest.approx(-1.14027, abs=1e-5)


def test_curve_at_lower_power_picks_the_nearest_level() -> None:
    # P_max = 3: v_r = v(3) = 5, v_l = 5 · 0.895/1.105 = 4.05
    p = plan(Curve(50.0, 90.0, power=3), DIDI)
    assert p.power == WheelPair(2, 3)  # v(2) = 5 is 0.95 away, v(1) = 3 is 1.05 away
    assert nearest_power(DIDI, 3.9) == 1  # 0.9 from 3, 1.1 from 5


def test_wheel_speed_ratio_eq_1_3_1() -> None:
    assert wheel_speed_ratio(5.25, 10.5) == 0.0  # R = l/2: the inner wheel stands
    assert wheel_speed_ratio(1e12, 10.5) == pytest.approx(1.0)


def test_target_poses() -> None:
    assert target_pose(Translate(100.0)) == Pose(100.0, 0.0, 0.0)
    assert target_pose(Rotate(-30.0)) == Pose(0.0, 0.0, -30.0)
    left = target_pose(Curve(50.0, 90.0))
    assert (left.x_cm, left.y_cm, left.theta_deg) == pytest.approx((50.0, 50.0, 90.0))
    right = target_pose(Curve(50.0, -90.0))
    assert (right.x_cm, right.y_cm, right.theta_deg) == pytest.approx((50.0, -50.0, -90.0))
    half = target_pose(Curve(20.0, 180.0))
    assert (half.x_cm, half.y_cm) == pytest.approx((0.0, 40.0), abs=1e-12)


def test_a_square_path_closes_with_unwrapped_heading() -> None:
    square: list[Figure] = [Translate(100.0), Rotate(90.0)] * 4
    end = path_target_poses(square)[-1]
    assert (end.x_cm, end.y_cm) == pytest.approx((0.0, 0.0), abs=1e-9)
    assert end.theta_deg == 360.0
    corner = path_target_poses(square)[3]  # after translate, rotate, translate, rotate
    assert (corner.x_cm, corner.y_cm, corner.theta_deg) == pytest.approx((100.0, 100.0, 180.0))


@given(
    st.floats(-500, 500), st.floats(-500, 500), st.floats(-720, 720),
    st.floats(-500, 500), st.floats(-500, 500), st.floats(-720, 720),
)  # fmt: skip
def test_compose_with_the_inverse_returns_to_the_start(
    x: float, y: float, t: float, lx: float, ly: float, lt: float
) -> None:
    base = Pose(x, y, t)
    moved = compose(base, Pose(lx, ly, lt))
    c, s = math.cos(math.radians(t)), math.sin(math.radians(t))
    assert moved.x_cm - x == pytest.approx(c * lx - s * ly, abs=1e-9)
    assert moved.y_cm - y == pytest.approx(s * lx + c * ly, abs=1e-9)
    assert math.hypot(moved.x_cm - x, moved.y_cm - y) == pytest.approx(math.hypot(lx, ly), abs=1e-9)


def test_path_errors() -> None:
    assert path_errors(Translate(100.0), Pose(50.0, -2.0, 3.0)) == (-2.0, 3.0)
    lateral, overshoot = path_errors(Rotate(90.0), Pose(0.3, 0.4, 108.0))
    assert (lateral, overshoot) == pytest.approx((0.5, 18.0))
    assert path_errors(Rotate(-90.0), Pose(0.0, 0.0, -45.0)) == (0.0, 0.0)
    # on the ideal arc at 45°, heading 45° → no error; 2 cm outside and 5° ahead
    on_arc = Pose(50 * math.sin(math.pi / 4), 50 * (1 - math.cos(math.pi / 4)), 45.0)
    assert path_errors(Curve(50.0, 90.0), on_arc) == pytest.approx((0.0, 0.0), abs=1e-9)
    out = Pose(52 * math.sin(math.pi / 4), 50 - 52 * math.cos(math.pi / 4), 50.0)
    assert path_errors(Curve(50.0, 90.0), out) == pytest.approx((2.0, 5.0))
    mirrored = Pose(out.x_cm, -out.y_cm, -50.0)
    assert path_errors(Curve(50.0, -90.0), mirrored) == pytest.approx((2.0, -5.0))


def test_a_right_rotates_overshoot_is_negative_and_a_small_rotates_counts_too() -> None:
    assert path_errors(Rotate(-90.0), Pose(0.0, 0.0, -100.0)) == (0.0, -10.0)
    assert path_errors(Rotate(0.5), Pose(0.0, 0.0, 0.8)) == pytest.approx((0.0, 0.3))
    assert path_errors(Rotate(-0.5), Pose(0.0, 0.0, -0.8)) == pytest.approx((0.0, -0.3))


def test_a_curves_directional_error_wraps_to_a_half_turn_either_way() -> None:
    on_arc = Pose(50 * math.sin(math.pi / 4), 50 * (1 - math.cos(math.pi / 4)), 45.0 + 360.0)
    assert path_errors(Curve(50.0, 90.0), on_arc) == pytest.approx((0.0, 0.0), abs=1e-9)
    behind = Pose(on_arc.x_cm, on_arc.y_cm, 45.0 + 190.0)  # 190° ahead is 170° behind
    assert path_errors(Curve(50.0, 90.0), behind)[1] == pytest.approx(-170.0)
    twice = Pose(on_arc.x_cm, on_arc.y_cm, 45.0 - 2 * 360.0 + 10.0)
    assert path_errors(Curve(50.0, 90.0), twice)[1] == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("figure", "field", "rule"),
    [
        (Curve(5.0, 90.0), "figure.radius_cm", "at least l/2 = 5.25 cm"),
        (Translate(10.0, power=8), "figure.power", "from 0 to 7"),
        (Rotate(10.0, power=9), "figure.power", "from 0 to 7"),
    ],
)
def test_profile_rules_are_refused_with_the_field(figure: Figure, field: str, rule: str) -> None:
    with pytest.raises(InvalidInput) as caught:
        plan(figure, DIDI)
    assert caught.value.field == field
    assert rule in caught.value.rule


@pytest.mark.parametrize(
    ("text", "field", "rule"),
    [
        (b'[{"type": "translate", "distance_cm": 0}]', "[0].distance_cm", "must not be zero"),
        (b'[{"type": "rotate", "angle_deg": 0}]', "[0].angle_deg", "must not be zero"),
        (b'[{"type": "curve", "radius_cm": -3, "angle_deg": 9}]', "[0].radius_cm", "greater than zero"),
        (b'[{"type": "translate", "distance_cm": 1e999}]', "[0].distance_cm", "out of range"),
        (b'[{"type": "jump", "distance_cm": 1}]', "[0].type", "Invalid value 'jump'"),
        (b'[{"type": "rotate", "angle_deg": 9, "power": -1}]', "[0].power", ">= 0"),
        (b'[{"type": "rotate", "angle_deg": 9, "speed": 1}]', "[0]", "unknown field `speed`"),
    ],
)
def test_bad_figures_on_the_wire_name_the_field(text: bytes, field: str, rule: str) -> None:
    with pytest.raises(msgspec.ValidationError) as caught:
        msgspec.json.decode(text, type=FigurePath)
    error = InvalidInput.from_msgspec(caught.value)
    assert error.field == field
    assert rule in error.rule


def test_nan_built_in_python_is_refused() -> None:
    with pytest.raises(ValueError, match="distance_cm: must be a finite number"):
        Translate(math.nan)
    with pytest.raises(ValueError, match="radius_cm: must be a finite number"):
        Curve(math.inf, 90.0)


def test_a_path_file_decodes() -> None:
    text = b'[{"type": "translate", "distance_cm": 100}, {"type": "rotate", "angle_deg": 90},'
    text += b' {"type": "curve", "radius_cm": 50, "angle_deg": 90, "power": 5}]'
    assert msgspec.json.decode(text, type=FigurePath) == [
        Translate(100.0),
        Rotate(90.0),
        Curve(50.0, 90.0, power=5),
    ]
