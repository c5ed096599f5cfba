"""The Build HAT device through the real `buildhat` library against the fake HAT on a pty."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from collections.abc import Iterator

import msgspec
import pytest

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.rcx import MotorOutput
from services.hardware.buildhat.check import check
from services.hardware.buildhat.device import BuildHatDevice
from services.hardware.buildhat.fake_device import FakeBuildHatDevice
from services.hardware.buildhat.fake_hat import FakeHat
from services.hardware.contract import DeviceError, Reading

SPIKE = load_profile("spike")
FULL = MotorOutput("forward", 100)
FAR = WheelPair(100_000, 100_000)


def wait_for(condition: object, timeout_s: float = 3.0) -> None:
    """Poll a condition on the position stream (the HAT's lines are not awaitable events)."""
    assert callable(condition)
    deadline = time.monotonic() + timeout_s
    while not condition():
        assert time.monotonic() < deadline, "timed out"
        time.sleep(0.005)


def newest(device: BuildHatDevice, timeout_s: float = 1.0) -> Reading:
    """`latest()`, waiting out a stream that a busy host's threads left silent for a moment (the
    bridge skips such a sample; these tests are about what the HAT does with the commands)."""
    deadline = time.monotonic() + timeout_s
    while True:
        try:
            return device.latest()
        except DeviceError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.005)


def drive(device: BuildHatDevice, left: MotorOutput, right: MotorOutput, seconds: float) -> Reading:
    """Renew the command every time base, as the bridge's clock does."""
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        device.apply(left, right, FAR, newest(device))
        time.sleep(SPIKE.time_base_ms / 1000.0)
    return newest(device)


@pytest.fixture
def device() -> Iterator[FakeBuildHatDevice]:
    d = FakeBuildHatDevice(SPIKE, noise=False)
    d.open(SPIKE.ports)
    try:
        yield d
    finally:
        d.close()


def test_the_library_opens_the_fake_hat_and_streams_both_motors_at_100_hz(device: FakeBuildHatDevice) -> None:
    assert device.describe()["A"] == "Medium Angular Motor (Cyan) (type 48)"
    assert device.describe()["C"] == "nothing"
    before = device.reports
    time.sleep(0.5)
    assert 80 <= device.reports - before <= 105  # two motors, a line each every 10 ms: 100 in 0.5 s
    reading = device.latest()
    assert time.monotonic() - reading.read_at < 0.05
    assert device.fake.firmware is not None and device.fake.firmware.unsupported == []


def test_full_power_drives_the_robot_forward_with_both_counts_rising(device: FakeBuildHatDevice) -> None:
    start = device.latest()
    end = drive(device, FULL, FULL, 1.0)
    assert end.left - start.left > 600 and end.right - start.right > 600  # the mirrored left counted up
    assert device.fake.truth().pose.x_cm > 25
    assert abs(device.fake.truth().pose.y_cm) < 2


def test_a_wheel_is_braked_on_the_line_that_shows_its_limit(device: FakeBuildHatDevice) -> None:
    drive(device, FULL, FULL, 0.5)
    since = newest(device)
    for _ in range(30):  # the command renewed every time base, counting from the same sample
        device.apply(FULL, FULL, WheelPair(90, 180), since)
        time.sleep(SPIKE.time_base_ms / 1000.0)
    end = newest(device)
    # the decision on the line that shows the limit (≤ a report's travel past it, 9 ticks at full
    # speed), or timed between lines from one before it (≤ a report and the brake's dead time
    # ahead, 14 ticks), whatever the host's load (the lines are taken in order); then, from the
    # limit or the late line, the link and the braked coast
    on = device.braked_on
    assert on[0] is not None and on[1] is not None
    assert 90 - 14 <= on[0] - since.left <= 90 + 9 and 180 - 14 <= on[1] - since.right <= 180 + 9
    assert end.left - since.left >= 90 and end.left - max(since.left + 90, on[0]) <= 25
    assert end.right - since.right >= 180 and end.right - max(since.right + 180, on[1]) <= 25
    assert [state for state, _ in device.fake.motor_state()[:2]] == ["pwm", "pwm"]


def test_brake_and_float(device: FakeBuildHatDevice) -> None:
    coasted = {}
    for mode in ("stop", "float"):
        drive(device, FULL, FULL, 0.6)
        at = device.latest()
        device.apply(MotorOutput(mode), MotorOutput(mode), FAR, at)  # type: ignore[arg-type]
        time.sleep(0.5)
        coasted[mode] = device.latest().right - at.right
    assert device.fake.motor_state()[1][0] == "coast"
    assert 0 < coasted["stop"] < coasted["float"]


def test_the_hat_brakes_by_itself_when_no_command_renews_the_pulse(device: FakeBuildHatDevice) -> None:
    drive(device, FULL, FULL, 0.5)
    device.apply(FULL, FULL, FAR, device.latest())  # the last command: nobody renews it
    time.sleep(device.pulse_s + 0.2)
    assert device.fake.motor_state()[:2] == [("pwm", 0.0), ("pwm", 0.0)]
    a = device.latest()
    time.sleep(0.1)
    assert device.latest().right == a.right


def test_a_silent_link_is_reported_and_the_hat_still_stops_by_itself(device: FakeBuildHatDevice) -> None:
    drive(device, FULL, FULL, 0.5)
    device.fake.go_silent()
    with pytest.raises(DeviceError, match="position line"):
        wait_for(lambda: device.latest() is None, timeout_s=1.0)
    wait_for(lambda: device.fake.motor_state()[:2] == [("pwm", 0.0), ("pwm", 0.0)], timeout_s=1.0)


def test_a_profile_whose_ports_do_not_fit_is_refused() -> None:
    wrong = msgspec.structs.replace(SPIKE.ports, motor_left="C", sensor_left="C")  # nothing on the fake's C
    d = FakeBuildHatDevice(SPIKE)
    with pytest.raises(InvalidInput) as caught:
        d.open(wrong)
    assert caught.value.field == "ports.motor_left"
    assert "nothing on port C" in caught.value.rule
    split = msgspec.structs.replace(SPIKE.ports, sensor_right="D")
    with pytest.raises(InvalidInput) as caught:
        FakeBuildHatDevice(SPIKE).open(split)
    assert caught.value.field == "ports.sensor_right"
    with pytest.raises(InvalidInput, match="one of A, B, C, D"):
        FakeBuildHatDevice(SPIKE).open(msgspec.structs.replace(SPIKE.ports, motor_left="S1"))


def test_no_hat_on_the_path_is_a_device_error() -> None:
    with FakeHat(SPIKE) as fake:
        fake.go_silent()  # a pty that never answers
        d = BuildHatDevice(SPIKE, fake.path, open_timeout_s=1.0)
        with pytest.raises(DeviceError, match="no Build HAT answered"):
            d.open(SPIKE.ports)
    with pytest.raises(DeviceError, match="no Build HAT on /nonexistent"):
        BuildHatDevice(SPIKE, "/nonexistent/serial").open(SPIKE.ports)


def test_the_counts_wrap_as_the_hat_counter_does() -> None:
    d = FakeBuildHatDevice(SPIKE, noise=False, initial_position=2**31 - 300)
    d.open(SPIKE.ports)
    try:
        start = newest(d)
        assert (start.left, start.right) == (2**31 - 300, 2**31 - 300)
        end = drive(d, FULL, FULL, 0.8)
        assert end.right < 0 and end.left < 0  # past 2**31 − 1 on to −2**31 and up
        assert (end.right - start.right) % 2**32 == pytest.approx((end.left - start.left) % 2**32, abs=30)
    finally:
        d.close()


def test_a_closed_hat_opens_again_in_the_same_process() -> None:
    for _ in range(2):
        d = FakeBuildHatDevice(SPIKE)
        info = d.open(SPIKE.ports)
        assert (info.kind, info.battery_mv, info.counter_max) == ("Build HAT", 8100, 2**31 - 1)
        d.close()


def test_lejon_fake_device_buildhat_prints_its_pty_and_serves_the_library() -> None:
    proc = subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", "fake-device", "buildhat", "--no-noise"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/")
        d = BuildHatDevice(SPIKE, path)
        info = d.open(SPIKE.ports)
        try:
            assert info.transport == f"serial {path}"
            end = drive(d, FULL, FULL, 0.5)
            assert end.left > 200 and end.right > 200
        finally:
            d.close()
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=5) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_hardware_check_spins_each_wheel_and_says_which_way_it_counted() -> None:
    lines: list[str] = []
    assert check(FakeBuildHatDevice(SPIKE, noise=False), SPIKE, spin=True, say=lines.append)
    assert lines[0].startswith("Build HAT on /dev/pts/") and "input 8.10 V" in lines[0]
    assert "  port A: Medium Angular Motor (Cyan) (type 48)  <- the left wheel" in lines
    assert any(line.startswith("counts: left 0, right 0; position lines") for line in lines)
    spins = [line for line in lines if "commanded forward" in line]
    assert [line.split(":")[0] for line in spins] == ["left wheel", "right wheel"]
    assert all("as the profile expects" in line for line in spins)
    moved = [int(line.split("counted ")[1].split()[0]) for line in spins]
    assert all(45 <= m <= 70 for m in moved)  # the limit, then the braked coast
    assert all(line.endswith("the other wheel +0") for line in spins)


def test_hardware_check_finds_a_wheel_that_counts_the_wrong_way_for_the_profile() -> None:
    told = msgspec.structs.replace(SPIKE, sensors_count_backward=True)  # the robot's do not
    lines: list[str] = []
    assert not check(FakeBuildHatDevice(told, robot=SPIKE, noise=False), told, spin=True, say=lines.append)
    assert any(
        "left wheel: commanded forward, counted +" in line and "the wrong way" in line for line in lines
    )
