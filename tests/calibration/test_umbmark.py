"""UMBmark: Borenstein & Feng's formulas by hand, and what a corrected profile does to the odometry."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lejon_bus.figures import compose, plan
from lejon_bus.kinematics import Constants
from lejon_bus.odometry import increments
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.figures import Rotate, Translate
from schemas.profile import DriveParameters
from services.calibration.umbmark.core import (
    Run,
    Umbmark,
    corrected_geometry,
    exact_geometry,
    predicted_errors,
    predicted_poses,
    return_error,
    sandwich,
    scatter,
    simulate_umbmark,
    square,
    turn,
    warm_up,
    with_geometry,
)
from services.harness.lockstep import simulate
from services.rcx_sim.physics import RcxSimBatch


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
    geometry = corrected_geometry(profile, u, "formulas")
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
    # seed 0 of the benchmark at 40 runs: E_d − 1 +1.63‰ ± 0.16‰ for the simulator's +1.92‰; the
    # check on new slip noise (stream 1: the same robot, new runs), not on the estimate's own
    profile = load_profile("nxt")
    diameters, _ = RcxSimBatch(profile, [0]).geometry()
    true_e_d = diameters[0, 1] / diameters[0, 0]
    u = simulate_umbmark(profile, 100.0, 40, seed=0)
    fit = exact_geometry(u)
    assert fit.e_d - 1 == pytest.approx(true_e_d - 1, rel=0.2)
    assert abs(fit.e_d - true_e_d) < 2.5 * fit.e_d_sd
    fixed = simulate_umbmark(
        with_geometry(profile, corrected_geometry(profile, u)), 100.0, 40, seed=0, stream=1
    )
    assert fixed.e_max_syst_cm < u.e_max_syst_cm / 4


SIDE = 100.0


def _ideal(direction: str) -> Run:
    """A run as an odometry that drove the square exactly would measure it."""
    turn = -90.0 if direction == "cw" else 90.0
    return tuple(p for _ in range(4) for p in (Pose(SIDE, 0.0, 0.0), Pose(0.0, 0.0, turn)))


def _drive(run: Run, axle: float, e_d: float, e_b: float) -> tuple[float, float]:
    """What a robot with E_d, E_b really does on `run`, figure by figure with `compose`: the
    wheels of a leg of s travel s each, of a point turn of θ ∓θ·b/2, as the odometry believes;
    really s·c_L and s·c_R (the mean diameter kept, c_L + c_R = 2), an arc of their mean
    length and of heading (s_R·c_R − s_L·c_L)/(E_b·b) (so a point turn of unequal wheels moves)."""
    c_left, c_right = 2.0 / (e_d + 1.0), 2.0 * e_d / (e_d + 1.0)
    true = odo = Pose()
    for p in run:
        turn = math.radians(p.theta_deg)
        left, right = (p.x_cm, p.x_cm) if turn == 0.0 else (-turn * axle / 2.0, turn * axle / 2.0)
        length = (left * c_left + right * c_right) / 2.0
        theta = (right * c_right - left * c_left) / (e_b * axle)
        chord = length * (math.sin(theta / 2.0) / (theta / 2.0) if theta else 1.0)
        step = Pose(chord * math.cos(theta / 2.0), chord * math.sin(theta / 2.0), math.degrees(theta))
        true, odo = compose(true, step), compose(odo, p)
    return return_error(Pose(), true, Pose(), odo)


def test_the_exact_model_by_hand_a_robot_twice_as_wide_turns_45_degrees() -> None:
    # E_b = 2: each commanded 90° left turn is 45°; legs of 100 cm: (100, 0), + (70.71, 70.71),
    # + (0, 100), + (−70.71, 70.71): the robot ends at (100, 241.42) where its odometry is at (0, 0)
    e = predicted_errors([_ideal("ccw")], 10.0, 1.0, 2.0)
    assert e[0].tolist() == pytest.approx([100.0, 100.0 + 100.0 * math.sqrt(2.0)], abs=1e-9)
    assert predicted_errors([_ideal("cw"), _ideal("ccw")], 10.0, 1.0, 1.0) == pytest.approx(np.zeros((2, 2)))


@given(st.floats(0.99, 1.01), st.floats(0.97, 1.03))
def test_the_exact_model_is_the_robot_composed_figure_by_figure(e_d: float, e_b: float) -> None:
    for direction in ("cw", "ccw"):
        expected = _drive(_ideal(direction), 11.5, e_d, e_b)
        assert predicted_errors([_ideal(direction)], 11.5, e_d, e_b)[0] == pytest.approx(expected, abs=1e-9)


@pytest.mark.parametrize(("e_d", "e_b"), [(1.0, 1.0), (1.002, 0.997), (0.99, 1.03), (1.01, 0.97)])
def test_the_exact_fit_recovers_what_the_formulas_only_approximate(e_d: float, e_b: float) -> None:
    cw, ccw = _drive(_ideal("cw"), 11.5, e_d, e_b), _drive(_ideal("ccw"), 11.5, e_d, e_b)
    u = Umbmark(SIDE, 11.5, (cw,), (ccw,), (_ideal("cw"),), (_ideal("ccw"),))
    fit = exact_geometry(u)
    assert (fit.e_d, fit.e_b) == pytest.approx((e_d, e_b), abs=1e-7)
    assert fit.scatter_cm == pytest.approx(0.0, abs=1e-6)
    if e_d == 1.01:  # the formulas are first order: 1 % of E_d is 10 % off, the axle more
        assert abs(u.e_d - e_d) > 0.05 * (e_d - 1.0) and abs(u.e_b - e_b) > 0.2 * abs(e_b - 1.0)


def test_the_exact_fit_needs_each_runs_figures() -> None:
    with pytest.raises(ValueError, match="each run's figures"):
        exact_geometry(Umbmark(SIDE, 10.0, ((1.0, 2.0),), ((0.0, 1.0),)))


def test_umbmark_with_noise_off_finds_what_the_profile_believes_wrongly() -> None:
    # the ideal robot (nominal wheels) and a profile that believes the right wheel 0.5 % bigger
    # and the axle 2 % wider. UMBmark keeps the believed mean diameter (it cannot see a common
    # scale: a heading from ticks is ∝ D/b), so it must find E_d = 1/1.005 and E_b = (1/1.02)
    # over the mean diameter's 5.6/5.614; the corrected profile's D/b is the robot's again, and
    # its TRANSLATE 400 cm is off by the mean diameter's 0.25 % alone (1 cm) instead of ~35 cm
    nominal = load_profile("nxt")
    wrong = with_geometry(nominal, {"wheel_diameter_right_cm": 1.005 * 5.6, "axle_effective_cm": 1.02 * 11.5})
    u = simulate_umbmark(wrong, 100.0, 1, noise=False)
    fit = exact_geometry(u)
    assert fit.e_d - 1 == pytest.approx(1 / 1.005 - 1, rel=0.01)
    assert fit.e_b - 1 == pytest.approx((1 / 1.02) / (5.6 / 5.614) - 1, rel=0.01)
    fixed = with_geometry(wrong, corrected_geometry(wrong, u))
    right, left, axle = fixed.wheel_diameter_right_cm, fixed.wheel_diameter_left_cm, fixed.axle_effective_cm
    assert right is not None and left is not None and axle is not None
    assert right / left == pytest.approx(1.0, abs=1e-4)
    assert (left + right) / 2.0 == pytest.approx(5.614, rel=1e-5)  # the mean stays (c_L + c_R = 2)
    assert axle / ((left + right) / 2.0) == pytest.approx(11.5 / 5.6, rel=3e-4)

    def t400(p: DriveParameters) -> float:
        end = simulate(p, [Translate(400.0)], noise=False)
        return math.hypot(end.truth.x_cm - end.odometry.x_cm, end.truth.y_cm - end.odometry.y_cm)

    # 0.5 % of one wheel over 400 cm: a curve of 0.0025·400/11.5 rad, ~35 cm off at the end
    assert t400(wrong) > 30.0 and t400(fixed) < 1.5 and t400(nominal) < 0.5


def test_another_noise_stream_is_the_same_robot_on_other_slip() -> None:
    profile = load_profile("nxt")
    same = RcxSimBatch(profile, [3]).geometry(), RcxSimBatch(profile, [3], stream=2).geometry()
    assert same[0][0].tolist() == same[1][0].tolist() and same[0][1].tolist() == same[1][1].tolist()
    runs = [simulate(profile, [Translate(50.0)], seed=3, stream=k).truth for k in (0, 0, 2)]
    assert runs[0] == runs[1] != runs[2]
    assert simulate(profile, [Translate(50.0)], seed=3).truth == runs[0]  # 0: the seed's own noise


def test_the_daemon_refuses_a_negative_noise_stream(capsys: pytest.CaptureFixture[str]) -> None:
    from services.cli.main import main

    assert main(["run", "--noise-stream", "-1"]) == 2
    assert "noise-stream" in capsys.readouterr().err


def test_a_turn_in_place_measures_e_b_whatever_e_d_by_hand() -> None:
    # a turn run of 10 laps as the odometry measured it (3600° in place); a robot with E_b = 1.01
    # turns 3600°/1.01 = 3564.356°: the heading error −35.644°, whatever E_d (c_L + c_R = 2); the
    # wheels' unequal travel moves it only (E_d − 1)·dθ·b/4 = 0.002·62.83·11.5/4 = 0.36 cm on a
    # circle of whole laps, a chord near 0
    run: Run = (Pose(0.0, 0.0, 3600.0),)
    for e_d in (1.0, 1.002, 0.99):
        e = predicted_poses([run], 11.5, e_d, 1.01)[0]
        assert e[2] == pytest.approx(3600.0 / 1.01 - 3600.0, abs=1e-9)  # −35.6436°
        assert math.hypot(e[0], e[1]) < 0.5
    assert turn(10, "cw") == Rotate(-3600.0, correct=False) and warm_up("ccw") == Rotate(90.0, correct=False)
    with pytest.raises(ValueError, match="laps"):
        turn(0, "cw")


def test_the_long_run_scatter_by_hand() -> None:
    # ten chained runs, one coordinate: γ0 = Σr²/9 = 10/9, γ1 = Σ r_k·r_k+1 / 9 = (4 − 1 + 4)/9 = 7/9,
    # the long-run variance γ0 + 2·γ1 = 24/9: a block's errors that persist weigh more
    r = np.array([1.0] * 5 + [-1.0] * 5)[:, None]
    assert scatter(r, [(0, 10)])[0, 0] == pytest.approx(24.0 / 9.0, abs=1e-6)
    # alternating (an end's quantisation, the next run's start): γ0 + 2·γ1 = 10/9 − 2 < 0 is no
    # variance: γ0 alone; two blocks of five cut the lag-1 sum at the block boundary
    alternating = np.array([1.0, -1.0] * 5)[:, None]
    assert scatter(alternating, [(0, 10)])[0, 0] == pytest.approx(10.0 / 9.0, abs=1e-6)
    assert scatter(r, [(0, 5), (5, 10)])[0, 0] == pytest.approx((10.0 + 16.0) / 9.0, abs=1e-6)
    # few runs: γ0 (three runs of (x, y): Σx² = 5, Σy² = 2, over 2), no correlation between them
    few = np.array([[1.0, 1.0], [2.0, -1.0], [0.0, 0.0]])
    assert scatter(few, [(0, 3)]) == pytest.approx(np.diag([2.5, 1.0]), abs=1e-6)
    # per coordinate: x persists (24/9), y alternates (10/9, γ0 alone)
    both = np.hstack([r, alternating])
    assert scatter(both, [(0, 10)]) == pytest.approx(np.diag([24.0 / 9.0, 10.0 / 9.0]), abs=1e-6)


def _ideal_turn(direction: str, laps: int = 5) -> Run:
    return (Pose(0.0, 0.0, (-360.0 if direction == "cw" else 360.0) * laps),)


@settings(deadline=None, max_examples=25)  # four fits of 14 runs each: ~0.1 s an example
@given(st.floats(0.99, 1.01), st.floats(0.97, 1.03))
def test_the_exact_fit_recovers_e_d_and_e_b_from_positions_headings_and_turns(e_d: float, e_b: float) -> None:
    squares = {d: predicted_poses([_ideal(d)] * 3, 11.5, e_d, e_b) for d in ("cw", "ccw")}
    turns = {d: predicted_poses([_ideal_turn(d)] * 4, 11.5, e_d, e_b)[:, 2] for d in ("cw", "ccw")}
    u = Umbmark(
        SIDE,
        11.5,
        tuple((float(x), float(y)) for x, y, _ in squares["cw"]),
        tuple((float(x), float(y)) for x, y, _ in squares["ccw"]),
        (_ideal("cw"),) * 3,
        (_ideal("ccw"),) * 3,
        tuple(float(t) for t in squares["cw"][:, 2]),
        tuple(float(t) for t in squares["ccw"][:, 2]),
        tuple(float(t) for t in turns["cw"]),
        tuple(float(t) for t in turns["ccw"]),
        (_ideal_turn("cw"),) * 4,
        (_ideal_turn("ccw"),) * 4,
    )
    fit = exact_geometry(u)
    assert (fit.e_d, fit.e_b) == pytest.approx((e_d, e_b), abs=1e-7)
    assert fit.turn_scatter_deg == pytest.approx(0.0, abs=1e-5)


def test_the_exact_fit_refuses_headings_that_do_not_match_the_runs() -> None:
    u = Umbmark(SIDE, 10.0, ((1.0, 2.0),), ((0.0, 1.0),), (_ideal("cw"),), (_ideal("ccw"),), (1.0,), ())
    with pytest.raises(ValueError, match="cw_theta"):
        exact_geometry(u)


def test_turn_runs_pin_the_axle_down_on_a_simulated_nxt() -> None:
    # seed 1 (E_b − 1 −6.52‰ by the simulator's draws), 10 squares each way: the squares alone
    # leave E_b ± ~2‰; 10 turn runs of 5 laps each way (~90 s of driving) bring it to ± ~0.2‰
    profile = load_profile("nxt")
    diameters, axle = RcxSimBatch(profile, [1]).geometry()
    true_e_b = (axle[0] / profile.axle_cm) / (diameters[0].mean() / profile.wheel_diameter_cm)
    u = simulate_umbmark(profile, 100.0, 10, seed=1, turns=10, laps=5)
    assert len(u.turn_cw) == len(u.turn_ccw) == 10 and len(u.cw_theta) == 10
    squares_only = exact_geometry(
        dataclasses.replace(u, turn_cw=(), turn_ccw=(), turn_cw_figures=(), turn_ccw_figures=())
    )
    fit = exact_geometry(u)
    assert fit.e_b_sd < squares_only.e_b_sd / 4
    assert abs(fit.e_b - true_e_b) < 2.5 * fit.e_b_sd and fit.e_b - 1 == pytest.approx(true_e_b - 1, rel=0.2)
    # each turn's heading error is about −(E_b − 1)·1800°: +11.7° clockwise, −11.7° counter-clockwise
    assert np.mean(u.turn_cw) == pytest.approx(-1800.0 * (1 / true_e_b - 1), abs=1.5)
    assert np.mean(u.turn_ccw) == pytest.approx(1800.0 * (1 / true_e_b - 1), abs=1.5)


def test_a_heading_measured_modulo_360_is_unwrapped_by_the_ticks() -> None:
    from services.calibration.umbmark.procedure import _unwrapped_error

    # 10 laps and 5° (odometry), 350° measured from the mark (= −10°): the robot turned 3590°
    assert _unwrapped_error(350.0, 3595.0) == pytest.approx(-5.0)
    assert _unwrapped_error(-2.0, -3600.0) == pytest.approx(-2.0)


def test_the_sandwich_keeps_the_correlations_the_weights_leave_out_by_hand() -> None:
    # one group of two runs of (x, y), whitened by I, J coordinate-major: x of runs 0, 1, y of
    # runs 0, 1, each coordinate moved by its own parameter: A = JᵀJ = 2·I, every run's J_k = I.
    # The residuals (1, 1), (−1, −1): x and y fully correlated, Γ0 = [[2, 2], [2, 2]] (over R − 1
    # = 1); B = Σ J_kᵀ·Γ0·J_k = [[4, 4], [4, 4]], A⁻¹·B·A⁻¹ = [[1, 1], [1, 1]]: standard errors 1,
    # where (JᵀJ)⁻¹ alone would say 0.71
    jac = np.array([[1.0, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 1.0]])
    raw = [np.array([[1.0, 1.0], [-1.0, -1.0]])]
    cov = sandwich(jac, [np.eye(2)], raw, [[(0, 2)]])
    assert cov == pytest.approx(np.array([[1.0, 1.0], [1.0, 1.0]]), abs=1e-12)
    # uncorrelated and unit: the sandwich is (JᵀJ)⁻¹
    raw = [np.array([[1.0, 1.0], [-1.0, 1.0]])]
    assert sandwich(jac, [np.eye(2)], raw, [[(0, 2)]]) == pytest.approx(np.eye(2), abs=1e-12)
