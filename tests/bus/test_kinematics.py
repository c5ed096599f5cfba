"""The 2006 report's odometric constants (1.2.5–1.2.10) for DIDI, computed by hand from appendix A."""

import math

import pytest

from lejon_bus.kinematics import (
    Constants,
    angular_velocity,
    differential_ticks_per_degree,
    icc_radius,
    reference_velocity,
    ticks_effective,
    ticks_per_cm,
    ticks_per_degree,
)
from lejon_bus.profile import load_profile


@pytest.fixture
def didi() -> Constants:
    return Constants.of(load_profile("didi"))


def test_didi_ticks_effective_is_gear_times_nominal(didi: Constants) -> None:
    # eq. 1.2.5: 40/24 · 16 = 26.67 ticks per wheel turn
    assert didi.ticks_effective == pytest.approx(80 / 3)


def test_didi_tpc(didi: Constants) -> None:
    # eq. 1.2.6: 26.667 / (π · 7.0) = 1.2126 ticks per cm
    assert didi.tpc == pytest.approx(1.2126, abs=5e-5)
    assert didi.q_s_cm == pytest.approx(0.8247, abs=5e-5)  # eq. 1.2.9


def test_didi_dtpd_and_tpd_are_two_ninths_and_one_ninth(didi: Constants) -> None:
    # eq. 1.2.7/1.2.8: π·10.5/180 · 80/(3·7π) = 2/9 and half of it; the π cancel
    assert didi.dtpd == pytest.approx(2 / 9, rel=1e-12)
    assert didi.tpd == pytest.approx(1 / 9, rel=1e-12)


def test_didi_heading_quantisation_is_9_deg_in_rotation_and_4_5_in_a_curve(didi: Constants) -> None:
    # eq. 1.2.10 and remark 1.2.1: the point rotation's q_θ is twice the curve's
    assert didi.q_theta_rotate_deg == pytest.approx(9.0)
    assert didi.q_theta_curve_deg == pytest.approx(4.5)


def test_nxt_constants() -> None:
    k = Constants.of(load_profile("nxt"))
    assert k.ticks_effective == 360
    assert k.tpc == pytest.approx(360 / (math.pi * 5.6))
    assert k.tpd == pytest.approx(math.pi * 11.5 / 360 * 360 / (math.pi * 5.6))  # = 11.5/5.6


def test_formulas_one_by_one() -> None:
    assert ticks_effective(16, 3.0) == 48
    assert ticks_per_cm(10 * math.pi, 5.0) == pytest.approx(2.0)
    assert differential_ticks_per_degree(180 / math.pi, 2.0) == pytest.approx(2.0)
    assert ticks_per_degree(180 / math.pi, 2.0) == pytest.approx(1.0)


def test_forward_kinematics_of_the_dd() -> None:
    # eq. 1.2.2/1.2.3: v_l = 4, v_r = 6, l = 10 → R = 5 · 10/2 = 25, ω = 0.2, v = 5
    assert icc_radius(4.0, 6.0, 10.0) == pytest.approx(25.0)
    assert float(angular_velocity(4.0, 6.0, 10.0)) == pytest.approx(0.2)
    assert float(reference_velocity(4.0, 6.0)) == pytest.approx(5.0)
    assert icc_radius(5.0, 5.0, 10.0) == math.inf  # translation: R → ∞
    assert icc_radius(-5.0, 5.0, 10.0) == 0.0  # point rotation: R = 0
