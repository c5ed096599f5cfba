"""`lejon profile` and `lejon plan`: the JSON contract and the exit codes."""

import json

import pytest

from services.cli.main import main


def run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_profile_json_has_the_derived_constants(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "profile", "didi", "--json")
    data = json.loads(out)
    assert code == 0
    assert data["axle_cm"] == 10.5 and data["velocity_vector"] == [1, 3, 5, 5, 6, 6, 6, 6]
    derived = data["derived"]
    assert derived["tpc"] == pytest.approx(1.2126, abs=5e-5)
    assert derived["dtpd"] == pytest.approx(2 / 9)
    assert derived["tpd"] == pytest.approx(1 / 9)
    assert derived["q_theta_rotate_deg"] == pytest.approx(9.0)
    assert derived["q_theta_curve_deg"] == pytest.approx(4.5)
    assert derived["ticks_effective"] == pytest.approx(80 / 3)
    assert derived["q_s_cm"] == pytest.approx(1 / derived["tpc"])


def test_profile_text(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "profile", "hilde")
    assert code == 0 and "profile hilde (DDD)" in out and "tpd" in out


def test_plan_curve_json(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "plan", "curve", "50", "90", "--power", "7", "--json")
    data = json.loads(out)
    assert code == 0
    assert data["target_ticks"] == {"left": 85, "right": 105}
    assert data["direction"] == {"left": 1, "right": 1}
    assert data["power"] == {"left": 2, "right": 7}
    assert data["drift_setpoint"] == pytest.approx(1.14027, abs=1e-5)
    assert data["target_pose"] == pytest.approx({"x_cm": 50.0, "y_cm": 50.0, "theta_deg": 90.0})


def test_plan_rotate_on_nxt(capsys: pytest.CaptureFixture[str]) -> None:
    # NXT: TPD = π·11.5/360 · 360/(π·5.6) = 2.0536 ticks per degree → 90° = 184.8 → 185
    code, out, _ = run(capsys, "plan", "rotate", "-90", "--profile", "nxt", "--json")
    assert code == 0
    assert json.loads(out)["target_ticks"] == {"left": 185, "right": 185}
    assert json.loads(out)["direction"] == {"left": 1, "right": -1}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["plan", "translate", "0"], "invalid distance_cm: must not be zero"),
        (["plan", "curve", "3", "90"], "invalid figure.radius_cm: must be at least l/2 = 5.25 cm"),
        (["plan", "rotate", "90", "--power", "8"], "invalid figure.power: must be a power level from 0 to 7"),
        (["plan", "curve", "50"], "invalid curve: takes 2 value(s): radius_cm angle_deg"),
        (["plan", "translate", "nan"], "invalid distance_cm: must be a finite number"),
        (["profile", "nobody"], "invalid profile: no shipped profile or file named 'nobody'"),
        (["plan", "goto", "0", "0"], "invalid figure: goto: the path is at this pose already"),
        (["plan", "goto", "10"], "invalid goto: takes 2 or 3 value(s): x_cm y_cm theta_deg"),
        (["plan", "goto", "inf", "0"], "invalid x_cm: must be a finite number"),
        (["simulate", "goto", "0", "0", "--no-noise"], "invalid figures[0]: goto: the path is at this pose"),
    ],
)
def test_invalid_input_exits_2_naming_the_field(
    capsys: pytest.CaptureFixture[str], argv: list[str], message: str
) -> None:
    code, out, err = run(capsys, *argv)
    assert code == 2 and out == ""
    assert message in err


def test_plan_goto_lists_its_legs_from_the_origin(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "plan", "goto", "30", "40", "180", "--json")
    legs = json.loads(out)["legs"]
    assert code == 0 and [leg["figure"]["type"] for leg in legs] == ["rotate", "translate", "rotate"]
    assert legs[0]["target_ticks"] == {"left": 6, "right": 6}  # 53.13° · TPD = 5.9 → 6 ticks (table 1.4)
    assert legs[1]["target_ticks"] == {"left": 61, "right": 61}  # 50 cm · TPC = 60.6 → 61 (table 1.3)
    end = legs[-1]["target_pose"]
    assert (end["x_cm"], end["y_cm"], end["theta_deg"]) == pytest.approx((30.0, 40.0, 180.0))


def test_simulate_goto_arrives_without_noise(capsys: pytest.CaptureFixture[str]) -> None:
    code, out, _ = run(capsys, "simulate", "goto", "40", "-30", "--no-noise", "--json")
    pose = json.loads(out)["odometry"]
    assert code == 0 and abs(pose["x_cm"] - 40.0) < 1.0 and abs(pose["y_cm"] + 30.0) < 1.0
