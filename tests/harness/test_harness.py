"""The in-process lockstep harness and `lejon simulate`."""

from __future__ import annotations

import gc
import json
import math
from pathlib import Path
from typing import Any

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lejon_bus.figures import compose, plan, relative
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services import kernel_threads
from services.cli.main import main
from services.harness import batch as harness_batch
from services.harness.batch import simulate_batch, simulate_paths
from services.harness.lockstep import SimulationStuck, simulate

DIDI = load_profile("didi")


def with_sim(profile: DriveParameters, **sim: float) -> DriveParameters:
    return msgspec.structs.replace(profile, sim=msgspec.structs.replace(profile.sim, **sim))


FIGURES: list[Figure] = [
    Translate(400, power=7),
    Translate(-50, power=1),
    Rotate(360, power=7),
    Rotate(-45, power=2),
    Curve(30, 180, power=7),
    Curve(100, -90, power=5),
    Curve(5.25, 90, power=4),
]


@pytest.mark.parametrize("name", ["didi", "hilde"])
@pytest.mark.parametrize("controller", ["open-loop", "lejon2006"])
@pytest.mark.parametrize("figure", FIGURES, ids=repr)
def test_without_noise_odometry_meets_truth_within_the_quantisation(
    name: str, controller: ControllerName, figure: Figure
) -> None:
    profile = load_profile(name)
    k = Constants.of(profile)
    result = simulate(profile, [figure], controller=controller, noise=False, correct=False).figures[0]
    # Each wheel's count is off by less than a tick, so θ by less than q_θ = 1/DTPD (eq. 1.2.10).
    assert abs(result.truth.theta_deg - result.odometry.theta_deg) <= k.q_theta_curve_deg
    # x, y within q_s = 1/TPC (eq. 1.2.9) plus the bend of a heading known only to q_θ along the way,
    # up to s · q_θ/2 over the length s (open loop too: whether the per-sample rounding cancels
    # depends on the motor dynamics, e.g. 1.1 cm off on the 100 cm curve with DIDI's calibration).
    s = (abs(result.ticks.left) + abs(result.ticks.right)) / (2 * k.tpc)
    slack = s * math.radians(k.q_theta_curve_deg) / 2
    assert abs(result.truth.x_cm - result.odometry.x_cm) <= k.q_s_cm + slack
    assert abs(result.truth.y_cm - result.odometry.y_cm) <= k.q_s_cm + slack


def test_the_same_seed_gives_the_same_result_bit_for_bit() -> None:
    path: list[Figure] = [Translate(100, power=4), Curve(40, -120), Rotate(200, power=3)]
    a, b = simulate(DIDI, path, seed=9), simulate(DIDI, path, seed=9)
    assert a == b
    assert simulate(DIDI, path, seed=10) != a


def test_robot_i_of_a_batch_equals_its_single_run() -> None:
    noisy = with_sim(DIDI, motor_gain_sd=0.05, slip_sd=0.05, wheel_diameter_sd=0.01, backlash_ticks=2.0)
    figures: list[Figure] = [
        *(Translate(120, power=p) for p in (0, 3, 7)),
        Rotate(90, power=5),
        Curve(50, 90),
    ]
    seeds = [4, 5, 6, 7, 8]
    batch = simulate_batch(noisy, figures, seeds)
    for i, (figure, seed) in enumerate(zip(figures, seeds, strict=True)):
        single = simulate(noisy, [figure], seed=seed).figures[0]
        assert (single.truth.x_cm, single.truth.y_cm) == (batch.truth_x[i], batch.truth_y[i])
        assert single.truth.theta_deg == batch.truth_theta_deg[i]
        assert (single.odometry.x_cm, single.odometry.theta_deg) == (batch.odo_x[i], batch.odo_theta_deg[i])
        assert single.steps == batch.steps[i]


def test_a_ddd_with_matched_motors_drives_straight_without_drift_control() -> None:
    hilde = with_sim(
        load_profile("hilde"), motor_gain_mismatch=0.0, motor_gain_sd=0.0, slip_sd=0.0, wheel_diameter_sd=0.0
    )
    ddd = simulate(hilde, [Translate(200, power=6)], controller="open-loop", seed=3, correct=False).figures[0]
    assert ddd.truth.theta_deg == 0.0 and ddd.truth.y_cm == 0.0
    # even with motors 10 % apart: the braked secondary differential keeps the wheels together
    mismatched = with_sim(hilde, motor_gain_mismatch=0.1)
    ddd = simulate(
        mismatched, [Translate(200, power=6)], controller="open-loop", seed=3, correct=False
    ).figures[0]
    assert ddd.truth.theta_deg == 0.0 and ddd.truth.y_cm == 0.0
    didi = with_sim(DIDI, motor_gain_mismatch=0.1, motor_gain_sd=0.0, slip_sd=0.0, wheel_diameter_sd=0.0)
    dd = simulate(didi, [Translate(200, power=6)], controller="open-loop", seed=3, correct=False).figures[0]
    # a DD with the same motors curves towards its weaker left wheel (and turns back at the end,
    # when the stronger one has stopped at its target and the weaker catches up)
    assert dd.truth.y_cm > 50.0


def test_a_path_composes_the_local_poses_and_headings_stay_unwrapped() -> None:
    path: list[Figure] = [Translate(50), Rotate(360, power=6), Curve(30, -90)]
    result = simulate(DIDI, path, seed=2)
    pose = result.figures[0].odometry
    for figure in result.figures[1:]:
        pose = compose(pose, figure.odometry)
    assert (result.odometry.x_cm, result.odometry.y_cm) == pytest.approx((pose.x_cm, pose.y_cm), abs=1e-9)
    assert result.odometry.theta_deg == pytest.approx(pose.theta_deg, abs=1e-9)
    turned = result.figures[0].odometry.theta_deg + result.figures[1].odometry.theta_deg
    assert turned > 350.0  # the path's heading after a full turn is about 360°, not about 0°
    assert result.steps == sum(f.steps for f in result.figures)
    assert result.sim_time_s == pytest.approx(result.steps * 0.1)
    assert result.ticks.left == sum(f.ticks.left for f in result.figures)


def run_cli(args: list[str], capsys: pytest.CaptureFixture[str]) -> tuple[int, str, str]:
    code = main(args)
    out = capsys.readouterr()
    return code, out.out, out.err


def test_cli_simulate_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run_cli(["simulate", "translate", "100", "--power", "4", "--seed", "3", "--json"], capsys)
    assert code == 0
    data = json.loads(out)
    assert set(data) == {"truth", "odometry", "ticks", "steps", "sim_time_s", "corrections"}
    assert set(data["truth"]) == {"x_cm", "y_cm", "theta_deg"} and set(data["ticks"]) == {"left", "right"}
    expected = simulate(DIDI, [Translate(100, power=4)], seed=3).figures[0]
    assert data["truth"]["x_cm"] == expected.truth.x_cm and data["steps"] == expected.steps
    assert (
        run_cli(["simulate", "translate", "100", "--power", "4", "--seed", "3", "--json"], capsys)[1] == out
    )


def test_cli_simulate_stop_rule(capsys: pytest.CaptureFixture[str]) -> None:
    args = ["simulate", "rotate", "90", "--power", "7", "--no-noise", "--no-correct"]
    args += ["--controller", "lejon2006", "--json"]  # the 2006 report's Steerer: stop on the target tick
    tick = json.loads(run_cli([*args, "--stop", "tick"], capsys)[1])
    sample = json.loads(run_cli([*args, "--stop", "sample"], capsys)[1])
    assert tick == json.loads(run_cli(args, capsys)[1])  # tick is DIDI's own
    target = plan(Rotate(90, power=7), DIDI).target_ticks.right
    # the sample stop runs on to the next sample: more ticks past, a bigger overshoot
    assert target <= tick["ticks"]["right"] < sample["ticks"]["right"]
    assert 90 < tick["odometry"]["theta_deg"] < sample["odometry"]["theta_deg"]


def test_cli_simulate_path(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "path.json"
    file.write_text(
        '[{"type": "translate", "distance_cm": 50}, {"type": "rotate", "angle_deg": -90, "power": 3}]'
    )
    code, out, _ = run_cli(
        ["simulate", "--path", str(file), "--no-noise", "--controller", "ppt1", "--json"], capsys
    )
    assert code == 0
    data = json.loads(out)
    assert len(data["figures"]) == 2 and data["steps"] == sum(f["steps"] for f in data["figures"])
    assert data["odometry"]["theta_deg"] == data["figures"][1]["odometry"]["theta_deg"]  # global poses


@pytest.mark.parametrize(
    ("args", "field"),
    [
        (["simulate", "curve", "3", "90"], "figures[0].radius_cm"),
        (["simulate", "translate", "10", "--power", "9"], "figures[0].power"),
        (["simulate"], "figure"),
        (["simulate", "--path", "/nonexistent/path.json"], "path"),
        (["simulate", "rotate", "0"], "angle_deg"),
    ],
)
def test_cli_simulate_refuses_bad_input_naming_the_field(
    args: list[str], field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    code, out, err = run_cli(args, capsys)
    assert code == 2 and out == ""
    assert f"invalid {field}:" in err


def test_cli_refuses_a_bad_path_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    file = tmp_path / "bad.json"
    file.write_text('[{"type": "translate", "distance_cm": "far"}]')
    code, _, err = run_cli(["simulate", "--path", str(file)], capsys)
    assert code == 2 and "invalid path[0].distance_cm:" in err


finite = st.floats(min_value=-1e3, max_value=1e3, allow_nan=False)


@given(finite, finite, finite, finite, finite, finite)
def test_relative_undoes_compose(bx: float, by: float, bt: float, x: float, y: float, t: float) -> None:
    base, local = Pose(bx, by, bt), Pose(x, y, t)
    back = relative(base, compose(base, local))
    assert (back.x_cm, back.y_cm, back.theta_deg) == pytest.approx((x, y, t), abs=1e-6)


def test_a_level_that_cannot_move_the_robot_fails_fast_instead_of_hanging(
    capsys: pytest.CaptureFixture[str],
) -> None:
    nxt = load_profile("nxt")  # NXT: no motion below power 9
    with pytest.raises(SimulationStuck, match=r"figures\[0\]"):
        simulate(nxt, [Translate(10, power=0)], noise=False)
    code, _, err = run_cli(["simulate", "translate", "10", "--power", "0", "--profile", "nxt"], capsys)
    assert code == 1 and "stopped moving" in err


def test_that_a_batch_leaves_the_garbage_collector_as_it_found_it() -> None:
    assert gc.isenabled()
    simulate_paths(load_profile("didi"), [[Translate(5.0)]], [0])
    assert gc.isenabled()
    gc.disable()
    try:
        simulate_paths(load_profile("didi"), [[Translate(5.0)]], [0])
        assert not gc.isenabled()
    finally:
        gc.enable()


def test_leg_ends_beside_the_physics_give_the_results_of_running_them_in_line(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    """From kernel_threads.PARALLEL_ROBOTS robots a sample's leg ends run on a thread beside the
    physics (`harness_batch._Beside`); below, in line. The same robots either way, to the bit, and robot
    i of the batch is its lone run: multi-leg paths, MoveMentor's moves, figure ends at many
    samples, the tracks."""
    paths: list[list[Figure]] = [
        [Translate(30.0, power=4), Rotate(90.0)],
        [Goto(20.0, 10.0, 0.0)],
        [Curve(25.0, 60.0, power=6), Translate(-10.0, power=2)],
    ]
    robots = [paths[i % 3] for i in range(kernel_threads.PARALLEL_ROBOTS)]
    seeds = list(range(len(robots)))
    beside = simulate_paths(DIDI, robots, seeds, track=(1, 500))
    monkeypatch.setattr(kernel_threads, "PARALLEL_ROBOTS", 10**9)  # everything in line, on one thread
    in_line = simulate_paths(DIDI, robots, seeds, track=(1, 500))
    assert beside == in_line
    assert sum(map(sum, beside.corrections)) > 0  # MoveMentor moved
    for i in (0, 1, 2, 500):
        alone = simulate(DIDI, robots[i], seed=seeds[i])
        assert [f.steps for f in alone.figures] == beside.steps[i]
        assert [f.corrections for f in alone.figures] == beside.corrections[i]
        assert (alone.truth, alone.odometry) == (beside.truth[i][-1], beside.odometry[i][-1])


class _FailingNavigator:
    """A navigator whose `finished` or steering parameters raise (`_Work`'s error order)."""

    def __init__(self, finished: Exception | None, params: Exception | None) -> None:
        self._finished, self._params = finished, params
        self.index, self.current, self.pose, self.done = 0, None, Pose(), False

    def finished(self, local: Pose) -> None:
        if self._finished is not None:
            raise self._finished

    def params(self) -> None:
        if self._params is not None:
            raise self._params


def test_leg_ends_raise_the_error_one_thread_would_raise_first() -> None:
    """One thread in the robots' order runs every `finished` first, then the steering parameters:
    robot 0's parameters fail, but robot 2's `finished` raised before them."""
    navigators: Any = [
        _FailingNavigator(None, ValueError("params of robot 0")),
        _FailingNavigator(None, None),
        _FailingNavigator(ValueError("finished of robot 2"), None),
        _FailingNavigator(ValueError("finished of robot 3"), None),
    ]
    work = harness_batch._Work(navigators, [0, 1, 2, 3], [(0.0, 0.0, 0.0)] * 4, {})
    work.run()
    with pytest.raises(ValueError, match="finished of robot 2"):
        work.result()
    work = harness_batch._Work(navigators[:2], [0, 1], [(0.0, 0.0, 0.0)] * 2, {})
    work.run()
    with pytest.raises(ValueError, match="params of robot 0"):
        work.result()
