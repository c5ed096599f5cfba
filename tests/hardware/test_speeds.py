"""`lejon hardware check --speeds`: a robot's own velocity vector, measured through the bridge's
device (nxt-python on a fake brick, buildhat on a fake HAT), and the interpolation it prints."""

from __future__ import annotations

import ast
import re
from typing import Any

import msgspec
import pytest

from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.rcx import MotorOutput
from services.cli.main import main
from services.hardware.contract import DeviceError, Reading
from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick
from services.hardware.speeds import LevelSpeed, measure, measured_levels, velocity_vector
from services.rcx_sim.physics import ppt1_speed


def printed_vector(out: str) -> list[float]:
    match = re.search(r"^velocity_vector = (\[.*\])$", out, re.MULTILINE)
    assert match, out
    vector = ast.literal_eval(match.group(1))
    assert isinstance(vector, list)
    return [float(v) for v in vector]


def test_the_levels_measured_are_eleven_across_a_hundred_and_every_one_of_eight() -> None:
    assert measured_levels(load_profile("nxt")) == list(range(0, 101, 10))
    assert measured_levels(load_profile("didi")) == list(range(8))


def test_the_vector_is_linear_between_measured_levels_in_ticks_per_time_base() -> None:
    profile = msgspec.structs.replace(load_profile("nxt"), time_base_ms=50)
    # ticks/s, the two wheels' mean: 0 at level 0, 400 at 50, 900 at 100
    speeds = [LevelSpeed(0, 0.0, 0.0), LevelSpeed(50, 380.0, 420.0), LevelSpeed(100, 890.0, 910.0)]
    vector = velocity_vector(speeds, profile)
    assert len(vector) == 101
    # 400 ticks/s × 0.05 s = 20 ticks per time base; halfway to 45 at level 75
    assert (vector[0], vector[25], vector[50], vector[75], vector[100]) == (0.0, 10.0, 20.0, 32.5, 45.0)


def test_levels_beyond_the_measured_ones_take_the_nearest() -> None:
    profile = msgspec.structs.replace(load_profile("nxt"), time_base_ms=20)
    vector = velocity_vector([LevelSpeed(20, 100.0, 100.0), LevelSpeed(80, 600.0, 600.0)], profile)
    assert vector[:21] == [2.0] * 21 and vector[80:] == [12.0] * 21
    with pytest.raises(ValueError, match="no level"):
        velocity_vector([], profile)


def test_an_nxt_measures_the_speeds_of_its_robot_and_its_profile_agrees(capsys: Any) -> None:
    """The fake brick's robot drives each level at its PPT1 speed × battery (× its motors' gain, 1 %
    apart): the measured vector is within 4 % of that at every moving level, and the shipped
    nxt.toml, which says it is that robot's vector, within 4 % of what is measured."""
    profile = load_profile("nxt")
    with FakeBrick(profile, LATENCIES["usb"], seed=3) as brick:
        host, port = brick.serve_socket()
        assert main(["hardware", "check", "--transport", f"socket:{host}:{port}", "--speeds"]) == 0
    out = capsys.readouterr().out
    assert "the robot turns in place" in out and out.count("  level ") == 11
    measured = printed_vector(out)
    assert len(measured) == 101 and measured[0] == 0.0
    per_tb = profile.time_base_ms / 1000.0
    for level in range(10, 101, 10):
        robot = ppt1_speed(profile, level) * profile.sim.battery * per_tb
        assert measured[level] == pytest.approx(robot, rel=0.04), level
        assert profile.velocity_vector[level] == pytest.approx(measured[level], rel=0.04), level


def test_a_build_hat_measures_the_speeds_of_its_robot(capsys: Any) -> None:
    profile = load_profile("spike")
    assert main(["hardware", "check", "--hardware", "buildhat", "--device", "fake", "--speeds"]) == 0
    out = capsys.readouterr().out
    measured = printed_vector(out)
    assert len(measured) == 101 and measured[0] == 0.0
    for level in range(10, 101, 10):  # the spike profile's vector is its robot's PPT1 curve
        assert measured[level] == pytest.approx(profile.velocity_vector[level], rel=0.04), level


def test_a_device_whose_counts_stop_coming_ends_the_measurement_with_a_clear_error() -> None:
    """The loop is bounded: a read time that stands still (a stream gone quiet) is an error, not
    a measurement for ever; the wheels are braked on the way out."""
    profile = load_profile("nxt")
    applied: list[tuple[str, str]] = []

    class Frozen:
        def read(self) -> Reading:
            return Reading(0, 0, 100.0, 0.0)

        def apply(self, left: MotorOutput, right: MotorOutput, limit: WheelPair, since: Reading) -> None:
            applied.append((left.mode, right.mode))

    with pytest.raises(DeviceError, match="stopped coming at level 0"):
        measure(Frozen(), profile, sleep=lambda s: None)  # type: ignore[arg-type]
    assert 0 < len(applied) <= 3 * 1.2 / 0.05 + 1 and applied[-1] == ("stop", "stop")
