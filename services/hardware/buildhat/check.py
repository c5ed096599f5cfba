"""`lejon hardware check` for the Build HAT: the first thing to run when wiring a robot.

It opens the HAT through the library, prints the firmware, the input voltage, what is on each
port and the two wheels' counts, measures the position stream for half a second, and with
`spin` turns each wheel a few degrees forward (one at a time, at a low level, the HAT's pulse
renewed every time base) and says which way it counted against what the profile expects; with
`speeds`, each level's speed and the profile's velocity vector (`services/hardware/speeds.py`).
"""

from __future__ import annotations

import time
from collections.abc import Callable

from schemas.common import WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import MotorOutput
from services.hardware.buildhat.device import BuildHatDevice
from services.hardware.speeds import report

SPIN_LEVEL_SHARE = 0.3
"""A spin drives at this share of power_max: slow enough to watch, fast enough to overcome friction."""
SPIN_TICKS = 45
"""How far a spin turns a wheel: an eighth of a turn of a 1° encoder."""
STREAM_S = 0.5


def expected_sign(profile: DriveParameters) -> int:
    """Which way a wheel's count goes for a `forward` command, as the steerer takes it: up,
    unless exactly one of motors_reversed and sensors_count_backward holds."""
    return -1 if profile.motors_reversed != profile.sensors_count_backward else 1


def check(
    device: BuildHatDevice,
    profile: DriveParameters,
    spin: bool,
    say: Callable[[str], None] = print,
    *,
    speeds: bool = False,
) -> bool:
    """Print what the HAT says, (with `spin`) how each wheel counts and (with `speeds`) each
    level's speed and the velocity vector; False if a wheel counted the wrong way or not at all."""
    info = device.open(profile.ports)
    try:
        volts = f"{info.battery_mv / 1000:.2f} V" if info.battery_mv is not None else "unknown"
        say(f"{info.kind} on {device.device}: firmware {info.firmware}, input {volts}")
        for port, what in device.describe().items():
            role = [
                w
                for w, p in (("left", profile.ports.motor_left), ("right", profile.ports.motor_right))
                if p == port
            ]
            say(f"  port {port}: {what}" + (f"  <- the {role[0]} wheel" if role else ""))
        start = device.reports
        time.sleep(STREAM_S)
        reading = device.latest()
        rate = (device.reports - start) / STREAM_S
        say(
            f"counts: left {reading.left}, right {reading.right}; "
            f"position lines {rate:.0f}/s (200 expected: 2 × 100 Hz)"
        )
        ok = all(_spin(device, profile, wheel, say) for wheel in (0, 1)) if spin else True
        if speeds and ok:
            report(device, profile, say)
        return ok
    finally:
        device.close()


def _spin(device: BuildHatDevice, profile: DriveParameters, wheel: int, say: Callable[[str], None]) -> bool:
    level = max(profile.power_min, round(SPIN_LEVEL_SHARE * profile.power_max))
    drive, still = MotorOutput("forward", level), MotorOutput("stop")
    start = device.latest()
    limit = WheelPair(SPIN_TICKS, SPIN_TICKS)
    deadline = time.monotonic() + 1.0
    while time.monotonic() < deadline:
        device.apply(*((drive, still) if wheel == 0 else (still, drive)), limit, start)
        time.sleep(profile.time_base_ms / 1000.0)
        now = device.latest()
        if abs((now.left, now.right)[wheel] - (start.left, start.right)[wheel]) >= SPIN_TICKS:
            break
    device.apply(still, still, WheelPair(0, 0), start)
    time.sleep(0.2)
    end = device.latest()
    name = ("left", "right")[wheel]
    counted = (end.left - start.left, end.right - start.right)[wheel]
    other = (end.right - start.right, end.left - start.left)[wheel]
    expect = expected_sign(profile)
    if counted == 0:
        say(
            f"{name} wheel: did not count (is its motor on port "
            f"{(profile.ports.motor_left, profile.ports.motor_right)[wheel]}?)"
        )
        return False
    ok = (counted > 0) == (expect > 0)
    verdict = (
        "as the profile expects"
        if ok
        else (
            "the wrong way for the profile: check motors_reversed, sensors_count_backward "
            "and which motor is mirrored"
        )
    )
    say(f"{name} wheel: commanded forward, counted {counted:+d} ({verdict}); the other wheel {other:+d}")
    return ok
