"""The fake Build HAT's firmware on its own: the protocol's commands and the motors behind them."""

from __future__ import annotations

import pytest

from lejon_bus.profile import load_profile
from services.hardware.buildhat.firmware import HatFirmware, wrap_int32

SPIKE = load_profile("spike")


def hat(**kwargs: object) -> HatFirmware:
    return HatFirmware(SPIKE, version=1737564117, noise=False, **kwargs)  # type: ignore[arg-type]


def run(firmware: HatFirmware, seconds: float) -> list[str]:
    return firmware.advance(firmware.time + seconds)


def reports(lines: list[str], prefix: str) -> list[list[int]]:
    return [[int(v) for v in line.split(": ")[1].split()] for line in lines if line.startswith(prefix)]


def test_the_handshake_answers_the_version_and_lists_the_two_motors() -> None:
    f = hat()
    assert f.command("version", 0.0) == ["Firmware version: 1737564117 2025-01-22T16:41:57+00:00"]
    listed = f.command("list", 0.0)
    headers = [line for line in listed if line[:1] == "P"]
    assert headers == [
        "P0: connected to active ID 30",
        "P1: connected to active ID 30",
        "P2: no device detected",
        "P3: no device detected",
    ]
    assert f.command("vin", 0.0) == ["8.10 V"]
    assert f.command("frobnicate", 0.0) == ["Error"]
    assert f.unsupported == ["frobnicate"]


def test_a_combi_streams_speed_position_and_absolute_position_at_the_selected_rate() -> None:
    f = hat()
    f.command("port 0 ; combi 0 1 0 2 0 3 0 ; select 0 ; selrate 10", 0.0)
    f.command("port 1 ; combi 0 1 0 2 0 ; select 0 ; selrate 50", 0.0)
    lines = run(f, 1.0)
    assert len(reports(lines, "P0C0:")) == 100
    assert len(reports(lines, "P1C0:")) == 20
    assert all(len(r) == 3 for r in reports(lines, "P0C0:"))
    f.command("port 0 ; select", f.time)
    assert reports(run(f, 0.5), "P0C0:") == []


def test_pwm_drives_forward_and_the_mirrored_left_motor_counts_backward() -> None:
    f = hat()
    f.command("port 0 ; combi 0 1 0 2 0 3 0 ; select 0 ; port 1 ; combi 0 1 0 2 0 3 0 ; select 0", 0.0)
    f.command("plimit 1 ; port 0 ; pwm ; set -1 ; port 1 ; pwm ; set 1", 0.0)
    lines = run(f, 1.0)
    left, right = reports(lines, "P0C0:")[-1], reports(lines, "P1C0:")[-1]
    assert left[1] < -700 and right[1] > 700  # POS, degrees in one second near full speed
    assert right[0] == pytest.approx(90, abs=3)  # SPEED: °/s ÷ 10, ~900 °/s
    assert -180 <= left[2] < 180
    assert f.truth().pose.x_cm > 30  # the robot rolled forward


def test_the_power_limit_scales_the_duty_and_starts_at_a_tenth() -> None:
    slow, fast = hat(), hat()
    slow.command("port 1 ; pwm ; set 1", 0.0)
    fast.command("port 1 ; port_plimit 1 ; pwm ; set 1", 0.0)
    run(slow, 1.0)
    run(fast, 1.0)
    assert 0 < slow.position(1) < 0.3 * fast.position(1)


def test_a_brake_stops_sooner_than_a_coast() -> None:
    coasted = {}
    for stop in ("coast", "pwm ; set 0"):
        f = hat()
        f.command("plimit 1 ; port 1 ; pwm ; set 1", 0.0)
        run(f, 1.0)
        at = f.position(1)
        f.command(f"port 1 ; {stop}", f.time)
        run(f, 1.0)
        coasted[stop] = f.position(1) - at
    assert 0 < coasted["pwm ; set 0"] < coasted["coast"]
    assert coasted["pwm ; set 0"] <= 15


def test_a_pulse_ends_by_itself_with_pulse_done_and_a_constant_setpoint_never_does() -> None:
    f = hat()
    f.command("plimit 1 ; port 0 ; pwm ; set pulse 1 0 0.1 0 ; port 1 ; pwm ; set 1", 0.0)
    lines = run(f, 0.2)
    assert lines.count("P0: pulse done") == 1
    assert f.ports[0].setpoint.at(f.time) == 0.0
    run(f, 5.0)  # no host: the constant setpoint holds on, the HAT has no watchdog
    assert f.ports[1].setpoint.at(f.time) == 1.0
    assert f.ports[1].controller == "pwm"


def test_off_is_pwm_zero_and_on_is_full_power() -> None:
    f = hat()
    f.command("port 0 ; on", 0.0)
    assert (f.ports[0].controller, f.ports[0].setpoint.at(0.0)) == ("pwm", 1.0)
    f.command("port 0 ; off", 0.0)
    assert (f.ports[0].controller, f.ports[0].setpoint.at(0.0)) == ("pwm", 0.0)


def test_the_position_counter_wraps_as_a_signed_32_bit_integer() -> None:
    f = hat(initial_position=2**31 - 50)
    f.command("plimit 1 ; port 1 ; pwm ; set 1", 0.0)
    run(f, 0.5)
    assert f.position(1) < 0
    assert wrap_int32(2**31) == -(2**31)


def test_the_sensors_update_every_10_ms_and_a_brake_acts_within_2_ms() -> None:
    f = hat()
    f.command("port 1 ; combi 0 1 0 2 0 3 0 ; select 0 ; selrate 0", 0.0)
    assert len(reports(f.advance(0.095), "P1C0:")) == 9
    assert f.time == pytest.approx(0.094)
    f.command("plimit 1 ; port 1 ; pwm ; set 1", f.time)
    run(f, 1.0)
    early, late = hat(), hat()
    for g in (early, late):
        g.command("plimit 1 ; port 1 ; pwm ; set 1", 0.0)
        run(g, 1.0)
    early.command("port 1 ; pwm ; set 0", early.time + 0.0005)
    late.command("port 1 ; pwm ; set 0", late.time + 0.0045)  # two steps later
    run(early, 0.5)
    run(late, 0.5)
    assert 0 < late.position(1) - early.position(1) <= 5  # ~900 ticks/s × 4 ms, one tick of rounding
