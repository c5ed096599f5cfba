"""The odometry of the 2006 report's 1.3.2, both its sum and the exact arc, with property tests."""

import math
from collections.abc import Sequence

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lejon_bus.kinematics import Constants, arc_step
from lejon_bus.odometry import OdometryMethod, PoseArrays, odometry_step
from lejon_bus.profile import load_profile

DIDI = Constants.of(load_profile("didi"))
METHODS = st.sampled_from(list(OdometryMethod))
TICKS = st.integers(min_value=-8, max_value=8)
STEPS = st.lists(st.tuples(TICKS, TICKS), min_size=1, max_size=60)


def run(steps: Sequence[tuple[float, float]], method: OdometryMethod) -> PoseArrays:
    pose = PoseArrays.zeros()
    for left, right in steps:
        pose = odometry_step(pose, left, right, DIDI, method)
    return pose


def test_one_sample_by_hand() -> None:
    # dT_l = 4, dT_r = 6: ds = 10/(2 TPC) = 4.1233 cm, dθ = 2/(10.5 TPC) rad = 9° (2 ticks · 4.5°)
    seed = run([(4, 6)], OdometryMethod.SEED)
    assert float(seed.theta) == pytest.approx(math.radians(9.0))
    ds = 10 / (2 * DIDI.tpc)
    assert float(seed.x) == pytest.approx(ds * math.cos(math.radians(9.0)))
    assert float(seed.y) == pytest.approx(ds * math.sin(math.radians(9.0)))
    arc = run([(4, 6)], OdometryMethod.ARC)
    chord = 2 * ds / math.radians(9.0) * math.sin(math.radians(4.5))
    assert float(arc.x) == pytest.approx(chord * math.cos(math.radians(4.5)))
    assert float(arc.y) == pytest.approx(chord * math.sin(math.radians(4.5)))


def test_straight_line_is_exact() -> None:
    pose = run([(6, 6)] * 20, OdometryMethod.ARC)
    assert float(pose.x) == pytest.approx(120 / DIDI.tpc)
    assert float(pose.y) == 0.0 and float(pose.theta) == 0.0


@given(STEPS, METHODS)
def test_pure_rotation_keeps_x_and_y(steps: list[tuple[int, int]], method: OdometryMethod) -> None:
    pose = run([(-r, r) for _, r in steps], method)
    assert float(pose.x) == 0.0 and float(pose.y) == 0.0
    total = sum(2 * r for _, r in steps)
    assert float(pose.theta) == pytest.approx(total / (DIDI.axle_cm * DIDI.tpc))


@given(STEPS, METHODS)
def test_mirrored_ticks_give_the_mirrored_pose(steps: list[tuple[int, int]], method: OdometryMethod) -> None:
    pose = run(steps, method)
    mirror = run([(r, l) for l, r in steps], method)
    assert float(mirror.x) == pytest.approx(float(pose.x), abs=1e-9)
    assert float(mirror.y) == pytest.approx(-float(pose.y), abs=1e-9)
    assert float(mirror.theta) == pytest.approx(-float(pose.theta), abs=1e-12)


@given(st.integers(min_value=3, max_value=200), st.floats(min_value=-6, max_value=6), METHODS)
def test_a_full_circle_closes(n: int, mean_ticks: float, method: OdometryMethod) -> None:
    # n equal samples whose heading changes add up to exactly 2π
    diff = 2 * math.pi * DIDI.axle_cm * DIDI.tpc / n
    pose = run([(mean_ticks - diff / 2, mean_ticks + diff / 2)] * n, method)
    assert float(pose.theta) == pytest.approx(2 * math.pi)
    assert float(pose.x) == pytest.approx(0.0, abs=1e-9)
    assert float(pose.y) == pytest.approx(0.0, abs=1e-9)


@given(STEPS)
def test_batch_equals_one_robot_at_a_time(steps: list[tuple[int, int]]) -> None:
    rng = np.random.default_rng(len(steps))
    scale = rng.integers(1, 3, size=4).astype(float)
    batch = PoseArrays.zeros(4)
    for left, right in steps:
        batch = odometry_step(batch, left * scale, right * scale, DIDI)
    for i in range(4):
        one = run([(left * scale[i], right * scale[i]) for left, right in steps], OdometryMethod.ARC)
        assert batch.x[i] == float(one.x) and batch.theta[i] == float(one.theta)


def test_arc_step_of_a_quarter_circle() -> None:
    # radius 10: path length 5π with a heading change of π/2 ends at (10, 10)
    x, y, t = arc_step(np.zeros(()), np.zeros(()), np.zeros(()), np.array(5 * math.pi), np.array(math.pi / 2))
    assert (float(x), float(y), float(t)) == pytest.approx((10.0, 10.0, math.pi / 2))
