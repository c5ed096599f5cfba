"""UMBmark: Borenstein & Feng's formulas by hand, and what a corrected profile does to the odometry."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lejon_bus.figures import plan
from lejon_bus.kinematics import Constants
from lejon_bus.odometry import increments
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.figures import Rotate, Translate
from services.harness import simulate
from services.rcx_sim.physics import RcxSimBatch
from services.umbmark import (
    Umbmark,
    corrected_geometry,
    return_error,
    simulate_umbmark,
    square,
    with_geometry,
)


def test_the_formulas_against_a_hand_computed_example() -> None:
    # L = 100 cm, b = 10 cm; cg_cw = (-4, 2), cg_ccw = (2, 3) from two runs each
    u = Umbmark(100.0, 10.0, ((-3.0, 1.0), (-5.0, 3.0)), ((1.0, 2.0), (3.0, 4.0)))
    assert u.cg_cw == (-4.0, 2.0) and u.cg_ccw == (2.0, 3.0)
    assert u.e_max_syst_cm == pytest.approx(math.sqrt(20.0))  # r_cw = 4.472 > r_ccw = 3.606
    # α = (x_cw + x_ccw)/(−4L) = (−4 + 2)/(−400) = 0.005 rad = 0.28648°; E_b = 90/(90 − 0.28648)
    assert u.alpha_rad == pytest.approx(0.005)
    assert u.e_b == pytest.approx(1.0031933, abs=1e-7)
    # β = (x_cw − x_ccw)/(−4L) = 0.015 rad; R = 50/sin(0.0075) = 6666.729; E_d = 6671.729/6661.729
    assert u.beta_rad == pytest.approx(0.015)
    assert u.radius_cm == pytest.approx(6666.729, abs=1e-3)
    assert u.e_d == pytest.approx(1.0015011, abs=1e-7)
    # c_L = 2/(E_d + 1) = 0.99925, c_R = 2/(1/E_d + 1) = 1.00075: the mean diameter stays
    profile = load_profile("didi")  # D = 7.0 cm, b = 10.5 cm
    geometry = corrected_geometry(profile, u)
    assert geometry["wheel_diameter_left_cm"] == pytest.approx(7.0 * 0.99925, abs=1e-6)
    assert geometry["wheel_diameter_right_cm"] == pytest.approx(7.0 * 1.00075, abs=1e-6)
    assert geometry["axle_effective_cm"] == pytest.approx(10.5 * 1.0031933, abs=1e-6)


def test_no_error_means_no_correction() -> None:
    u = Umbmark(200.0, 10.5, ((0.0, 0.0),), ((0.0, 0.0),))
    assert (u.e_max_syst_cm, u.e_d, u.e_b, u.radius_cm) == (0.0, 1.0, 1.0, math.inf)
    with pytest.raises(ValueError, match="at least one run"):
        _ = Umbmark(200.0, 10.5, (), ((0.0, 0.0),)).cg_cw


@given(
    st.floats(-0.02, 0.02),
    st.floats(-20, 20),
    st.floats(-20, 20),
    st.floats(-180, 180),
)
def test_the_return_error_is_frame_free(dx: float, x: float, y: float, heading: float) -> None:
    # the same run started anywhere, facing anywhere, has the same return error
    start = Pose(x, y, heading)
    true_end, calc_end = Pose(1.0 + dx, -2.0, 3.0), Pose(0.5, 0.25, 1.0)
    from lejon_bus.figures import compose

    e = return_error(start, compose(start, true_end), start, compose(start, calc_end))
    assert e == pytest.approx((0.5 + dx, -2.25), abs=1e-9)


def test_the_square_turns_right_clockwise() -> None:
    cw, ccw = square(50.0, "cw", power=3), square(50.0, "ccw")
    assert cw[:2] == [Translate(50.0, power=3, correct=False), Rotate(-90.0, power=3, correct=False)]
    assert len(cw) == 8
    assert ccw[1] == Rotate(90.0, correct=False)


def test_nominal_diameters_change_nothing() -> None:
    profile = load_profile("didi")
    explicit = with_geometry(
        profile, {"wheel_diameter_left_cm": 7.0, "wheel_diameter_right_cm": 7.0, "axle_effective_cm": 10.5}
    )
    assert Constants.of(explicit) == Constants.of(profile)
    for figure in (Translate(100.0), Rotate(-90.0), Translate(-30.0, power=2)):
        assert plan(figure, explicit) == plan(figure, profile)


def test_per_wheel_tpc_weights_each_wheels_ticks() -> None:
    profile = with_geometry(
        load_profile("nxt"), {"wheel_diameter_right_cm": 1.01 * load_profile("nxt").wheel_diameter_cm}
    )
    k = Constants.of(profile)
    ds, dtheta = increments(100.0, 100.0, k)  # equal ticks: the bigger right wheel went further
    assert float(ds) == pytest.approx(100.0 * (1.0 + 1.01) / (2.0 * k.tpc))
    assert float(dtheta) == pytest.approx(100.0 * 0.01 / (k.axle_cm * k.tpc))
    params = plan(Translate(100.0), profile)
    assert params.target_ticks.right == round(100.0 * k.tpc / 1.01) and params.target_ticks.left == round(
        100.0 * k.tpc
    )
    assert params.drift_setpoint < 0  # the right wheel counts fewer ticks for the same travel


def test_a_corrected_profile_changes_the_odometry_as_expected_with_noise_off() -> None:
    # With noise off the robot's wheels are the nominal ones. A profile that believes the right
    # wheel 1 % bigger gives it 1 % fewer ticks: the robot really curves right (Δθ ≈ −1 cm/l per
    # 100 cm), while its odometry, computing with the bigger wheel, believes it drove straight.
    nominal = load_profile("nxt")
    d, axle = nominal.wheel_diameter_cm, nominal.axle_cm
    believed = with_geometry(nominal, {"wheel_diameter_right_cm": 1.01 * d})
    before = simulate(nominal, [Translate(100.0)], noise=False).figures[0]
    after = simulate(believed, [Translate(100.0)], noise=False).figures[0]
    assert abs(before.truth.theta_deg) < 0.5 and abs(before.odometry.theta_deg) < 0.5
    expected = -math.degrees(1.0 / axle * 100.0 / 100.5)  # the right wheel ran 1 % less of ~100 cm
    assert after.truth.theta_deg == pytest.approx(expected, abs=0.6)
    assert abs(after.odometry.theta_deg) < 0.6
    # the same for the axle: a robot believed 4 % wider turns 4 % further than commanded
    wide = with_geometry(nominal, {"axle_effective_cm": 1.04 * axle})
    turn = simulate(wide, [Rotate(90.0)], noise=False).figures[0]
    assert turn.truth.theta_deg == pytest.approx(
        1.04 * simulate(nominal, [Rotate(90.0)], noise=False).figures[0].truth.theta_deg, rel=0.01
    )
    assert turn.odometry.theta_deg == pytest.approx(turn.truth.theta_deg / 1.04, rel=0.01)


def test_the_simulator_reads_out_its_own_geometry() -> None:
    profile = load_profile("nxt")
    diameters, axle = RcxSimBatch(profile, [0, 1]).geometry()
    ideal_d, ideal_axle = RcxSimBatch(profile, [0], noise=False).geometry()
    assert ideal_d.tolist() == [[profile.wheel_diameter_cm] * 2] and ideal_axle.tolist() == [profile.axle_cm]
    assert diameters.shape == (2, 2) and np.all(np.abs(diameters / profile.wheel_diameter_cm - 1) < 0.05)
    assert diameters[0, 1] != diameters[0, 0] and axle[0] != axle[1]


def test_umbmark_in_process_estimates_the_wheel_ratio_of_a_simulated_robot() -> None:
    profile = load_profile("nxt")
    diameters, _ = RcxSimBatch(profile, [0]).geometry()
    true_e_d = diameters[0, 1] / diameters[0, 0]
    u = simulate_umbmark(profile, 100.0, 2, seed=0, controller="lejon2006")
    assert u.e_d - 1 == pytest.approx(true_e_d - 1, rel=0.2)
    fixed = simulate_umbmark(
        with_geometry(profile, corrected_geometry(profile, u)), 100.0, 2, seed=0, controller="lejon2006"
    )
    assert fixed.e_max_syst_cm < u.e_max_syst_cm / 2
