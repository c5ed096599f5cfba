"""`lejon hardware check --speeds`: the robot's own velocity vector, measured on its wheels.

The velocity vector (ticks per time base at every power level, listing A.1 of the 2006 report)
is the navigator's model of the motors: the `lejon` controller inverts it to choose a level, and
a bridge whose device cannot brake on the tick times its brakes on it. A vector slower or faster
than the robot's wheels makes both brake at the wrong tick, so a robot of one's own wants its
own. Here each level drives the robot in place (left wheel backward, right forward: a point
turn, so the wheels carry the robot's weight and the robot needs no room), waits for the motors
to settle, and counts both wheels over a window; the levels between the measured ones are
interpolated.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

from schemas.common import WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import MotorOutput
from services.hardware.contract import DeviceError, Reading, WheelDevice

MEASURED_LEVELS = 11
"""Profiles with more levels than this are measured at this many, evenly from the lowest to the
highest (NXT and Build HAT: 0, 10, …, 100); fewer (the RCX's eight) at every one."""
SETTLE_S = 0.6
"""Time for a level's speed to settle before counting: several motor lags (60–80 ms)."""
WINDOW_S = 0.6
MAX_CYCLES_FACTOR = 3
"""A level gives up after this many times the time bases it should take (a device whose read
time stands still would keep it measuring for ever)."""
GUARD_TIME_BASES = 3
"""Each cycle's limit: this many time bases' travel at full speed, so that the device stops the
wheels by itself (the bridge's guard) if this command stops coming."""


@dataclass(frozen=True)
class LevelSpeed:
    """One level's speed on each wheel, ticks/s."""

    level: int
    left: float
    right: float


def measured_levels(profile: DriveParameters) -> list[int]:
    low, high = profile.power_min, profile.power_max
    if high - low + 1 <= MEASURED_LEVELS:
        return list(range(low, high + 1))
    return sorted({round(low + (high - low) * i / (MEASURED_LEVELS - 1)) for i in range(MEASURED_LEVELS)})


def velocity_vector(speeds: list[LevelSpeed], profile: DriveParameters) -> list[float]:
    """Ticks per time base at every level of the profile: the two wheels' mean at each measured
    level, linear between them, the nearest measured level's outside them; rounded to 0.01."""
    points = sorted((s.level, (s.left + s.right) / 2.0 * profile.time_base_ms / 1000.0) for s in speeds)
    if not points:
        raise ValueError("no level was measured")
    vector = []
    for level in range(profile.power_min, profile.power_max + 1):
        if level <= points[0][0]:
            value = points[0][1]
        elif level >= points[-1][0]:
            value = points[-1][1]
        else:
            upper = next(i for i, (p, _) in enumerate(points) if p >= level)
            (p0, v0), (p1, v1) = points[upper - 1], points[upper]
            value = v0 + (v1 - v0) * (level - p0) / (p1 - p0)
        vector.append(round(value, 2))
    return vector


def measure(
    device: WheelDevice,
    profile: DriveParameters,
    levels: list[int] | None = None,
    *,
    settle_s: float = SETTLE_S,
    window_s: float = WINDOW_S,
    sleep: Callable[[float], None] = time.sleep,
) -> list[LevelSpeed]:
    """Each level's speed on an open device, the robot turning in place; braked at the end. The
    command is renewed every time base, as the bridge does (a Build HAT's pulse, an NXT's guard)."""
    guard = math.ceil(GUARD_TIME_BASES * profile.max_ticks_per_time_base)
    time_base_s = profile.time_base_ms / 1000.0
    out: list[LevelSpeed] = []
    try:
        for level in levels if levels is not None else measured_levels(profile):
            back, forward = MotorOutput("backward", level), MotorOutput("forward", level)
            first: Reading | None = None
            last = device.read()
            started = last.read_at
            cycles = 0
            while last.read_at - started < settle_s + window_s:
                cycles += 1
                if cycles > MAX_CYCLES_FACTOR * (settle_s + window_s) / time_base_s:
                    raise DeviceError(f"the device's counts stopped coming at level {level}")
                device.apply(back, forward, WheelPair(guard, guard), last)
                sleep(time_base_s)
                last = device.read()
                if first is None and last.read_at - started >= settle_s:
                    first = last
            assert first is not None
            span = max(last.read_at - first.read_at, 1e-9)
            out.append(
                LevelSpeed(level, abs(last.left - first.left) / span, abs(last.right - first.right) / span)
            )
    finally:
        stop = MotorOutput("stop")
        device.apply(stop, stop, WheelPair(0, 0), device.read())
    return out


def report(device: WheelDevice, profile: DriveParameters, say: Callable[[str], None] = print) -> list[float]:
    """Measure, print each level and the profile line to paste; the vector."""
    say(f"speeds: the robot turns in place at each level, {SETTLE_S + WINDOW_S:.1f} s a level")
    speeds = measure(device, profile)
    per_tb = profile.time_base_ms / 1000.0
    for s in speeds:
        mean = (s.left + s.right) / 2.0
        mismatch = (s.right - s.left) / mean * 100.0 if mean > 0 else 0.0
        say(
            f"  level {s.level:3d}: left {s.left:6.0f}, right {s.right:6.0f} ticks/s "
            f"({mean * per_tb:6.2f} ticks per {profile.time_base_ms} ms; right − left {mismatch:+.1f} %)"
        )
    vector = velocity_vector(speeds, profile)
    levels = f"{profile.power_min}..{profile.power_max}"
    say(f"the profile's line (ticks per {profile.time_base_ms} ms at levels {levels}):")
    say(f"velocity_vector = [{', '.join(f'{v:g}' for v in vector)}]")
    return vector
