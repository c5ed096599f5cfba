"""Actuation (eq. 1.3.3, Algorithm 1): how the power offset dP reaches the motors, per drive type.

Motor outputs travel as integer arrays (`services.codes`). DD: motors (left, right). DDD: motors
(primary, secondary), where the secondary turning forward drives the right wheel forward and the
left backward (a left turn).
"""

from __future__ import annotations

import numpy as np

from lejon_bus.figures import nearest_power, velocity
from lejon_bus.kinematics import FloatArray
from schemas.profile import DriveParameters
from schemas.steer import SteeringParameters
from services.codes import BACKWARD, FORWARD, STOP, IntArray


def drive_mode(direction: IntArray, reversed_motors: bool) -> IntArray:
    """The motor mode that turns a wheel in travel direction D (appendix A: motors reversed)."""
    forward = (direction > 0) != reversed_motors
    return np.where(forward, FORWARD, BACKWARD).astype(np.int64)


def algorithm1(base: IntArray, setpoint: FloatArray, dp: FloatArray, profile: DriveParameters) -> IntArray:
    """Algorithm 1 on integer levels: one wheel is braked or accelerated by dP = K_r · u.

    The regulated wheel is the left one for v_d* >= 0 and the right one for v_d* < 0 (the inner
    wheel of a curve). dP > 0 means the right wheel is too slow against the left (e > 0, eq.
    1.3.2): brake the left, or accelerate the right. The printed algorithm's v_d* < 0 branch has
    the opposite sign, which contradicts the rule stated with eq. 1.3.2 ("e < 0: accelerate the
    left or brake the right") and drives a right curve away; the rule is followed here.
    A level below power_min floats the motor for that time base (no torque: the RCX's only way
    to go slower than its lowest level, which still turns the wheel; braking instead would stop
    the wheel within the time base and make the low levels oscillate); above power_max it
    saturates.
    """
    step = round_half_away(dp).astype(np.int64)
    right = setpoint < 0
    out = base.copy()
    out[:, 0] = np.where(right, base[:, 0], base[:, 0] - step)
    out[:, 1] = np.where(right, base[:, 1] + step, base[:, 1])
    return np.clip(out, profile.power_min - 1, profile.power_max)


def ddd_levels(params: SteeringParameters, profile: DriveParameters) -> tuple[int, int]:
    """Signed levels (primary, secondary) of a DDD for wheel-based steering parameters.

    v_l = a − b, v_r = a + b (chapter 2.2): the primary gives a = (v_l + v_r)/2, the secondary
    b = (v_r − v_l)/2, each at the nearest power level. Signed level n: 0 = brake (a braked
    secondary locks the differential, so the robot drives straight), ±k = power
    power_min + k − 1 turning forward/backward.
    """
    d, p = params.direction, params.power
    k = p.right - profile.power_min + 1
    if p.left == p.right and d.left == d.right:  # TRANSLATE: the primary at the figure's power
        return d.right * k, 0
    if p.left == p.right:  # ROTATE: the secondary at the figure's power
        return 0, d.right * k
    v_l = d.left * velocity(profile, p.left)
    v_r = d.right * velocity(profile, p.right)

    def level(v: float) -> int:
        if abs(v) < 1e-9:
            return 0
        n = nearest_power(profile, abs(v)) - profile.power_min + 1
        return n if v > 0 else -n

    return level((v_l + v_r) / 2.0), level((v_r - v_l) / 2.0)


def ddd_secondary(base: IntArray, dp: FloatArray, profile: DriveParameters) -> IntArray:
    """The drift PID acts on the secondary: n_s = n_s0 + round(dP), the primary is left alone."""
    top = profile.power_max - profile.power_min + 1
    out = base.copy()
    out[:, 1] = np.clip(base[:, 1] + round_half_away(dp).astype(np.int64), -top, top)
    return out


def signed_to_outputs(levels: IntArray, profile: DriveParameters) -> tuple[IntArray, IntArray]:
    """Signed DDD levels → (mode, power) arrays."""
    mode = np.where(levels == 0, STOP, drive_mode(np.sign(levels), profile.motors_reversed))
    power = np.where(levels == 0, 0, np.abs(levels) - 1 + profile.power_min)
    return mode.astype(np.int64), power.astype(np.int64)


def round_half_away(x: FloatArray) -> FloatArray:
    """Integer power levels: round to nearest, halves away from zero (symmetric for ±dP)."""
    return np.asarray(np.sign(x) * np.floor(np.abs(x) + 0.5), dtype=np.float64)
