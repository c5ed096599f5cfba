"""The `lejon` controller: steer each leg to its commanded end pose, and stop on it.

The 2006 controller regulates the drift velocity (eq. 1.3.2) and brakes each wheel when its
count reaches the target, so everything the odometry learns along the way is wasted: a heading
error stays, the coasting after the brake (seed 4.2.2) carries the robot past. This controller
works on the odometric pose instead, in the leg's commanded frame (`LegReference`), with two
loops in the manner of Pybricks' drive base, both on time-parametrised references:

- progress: the wheels' remaining ticks to the commanded end pose, recomputed from the pose every
  sample, and a speed reference that ramps up from rest (`Control.accel`) as fast as the motors
  follow, so the wheel that should go slower is never dragged along;
- heading: the heading the ideal path has at the robot's position, plus a cross-track term that
  steers the robot back onto the path (`Control.lateral_gain`), turned into a wheel speed
  difference (damped by the measured drift velocity of eq. 1.3.2) and faded out near the target,
  where the wheels' stop targets turn the last of the heading.

What is left to the actuator's eight torque levels: each wheel's speed reference becomes a power
level through the PPT1 plant (eq. 1.3.4) with its lag inverted (`Control.motor_lag_ms`); the
fraction between two levels is carried to the next time base (error diffusion), below the lowest
level the motor floats. The stop anticipates the coasting: the brick is told to brake each wheel
`stop_after` ticks early by the coasting its speed predicts (`Control.coast_ms`), and a wheel
whose remaining ticks are used up is braked and stays braked (the engine's rule).

Canonical form: a right curve is a left one mirrored (y, θ and the wheels swapped), a backward
TRANSLATE a forward one mirrored (x, θ), a right ROTATE a left one (θ). All arrays are (N,) or
(N, 2): one implementation steps one robot or a batch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from lejon_bus.kinematics import Constants, FloatArray
from schemas.profile import ControllerName, DriveParameters
from schemas.steer import SteeringParameters
from services.steerer.actuation import FLOAT, STOP, IntArray, drive_mode

BoolArray = npt.NDArray[np.bool_]

TRANSLATE, ROTATE, CURVE = 0, 1, 2
_KINDS = {"translate": TRANSLATE, "rotate": ROTATE, "curve": CURVE}


@dataclass(frozen=True)
class LegArrays:
    """The legs of N robots in canonical form (`LegReference`, mirrored), angles in radians."""

    kind: IntArray
    size: FloatArray
    """TRANSLATE: |distance| cm; ROTATE: |angle|; CURVE: radius cm."""
    angle: FloatArray
    """CURVE: |angle swept|."""
    mirror_x: FloatArray
    """−1 for a backward TRANSLATE: x and θ mirrored."""
    mirror_y: FloatArray
    """−1 for a right CURVE or ROTATE: y and θ mirrored, the wheels swapped (CURVE)."""
    start: FloatArray
    """(N, 3): x, y, θ of the robot's real start in the leg's commanded start frame."""

    @classmethod
    def of(cls, params: Sequence[SteeringParameters]) -> LegArrays:
        rows = []
        for p in params:
            ref = p.reference
            if ref is None:
                raise ValueError("reference: the lejon controller steers on a leg reference")
            s = ref.start
            start = (s.x_cm, s.y_cm, math.radians(s.theta_deg))
            kind = _KINDS[ref.kind]
            if kind == TRANSLATE:
                rows.append((kind, abs(ref.size), 0.0, math.copysign(1.0, ref.size), 1.0, start))
            elif kind == ROTATE:
                rows.append(
                    (kind, math.radians(abs(ref.size)), 0.0, 1.0, math.copysign(1.0, ref.size), start)
                )
            else:
                angle = math.radians(ref.angle_deg)
                rows.append((kind, ref.size, abs(angle), 1.0, math.copysign(1.0, angle), start))
        n = len(rows)
        return cls(
            np.array([r[0] for r in rows], dtype=np.int64).reshape(n),
            np.array([r[1] for r in rows], dtype=np.float64).reshape(n),
            np.array([r[2] for r in rows], dtype=np.float64).reshape(n),
            np.array([r[3] for r in rows], dtype=np.float64).reshape(n),
            np.array([r[4] for r in rows], dtype=np.float64).reshape(n),
            np.array([r[5] for r in rows], dtype=np.float64).reshape(n, 3),
        )


@dataclass
class LejonState:
    """Per robot and wheel: the observed speed (ticks per time base) and the dither carry."""

    speed: FloatArray
    carry: FloatArray

    @classmethod
    def zeros(cls, n: int) -> LejonState:
        return cls(np.zeros((n, 2)), np.zeros((n, 2)))


@dataclass(frozen=True)
class LejonOutputs:
    mode: IntArray
    power: IntArray
    stop_after: IntArray
    reached: BoolArray
    """Wheels with no tick left to drive: braked from now on."""


@dataclass(frozen=True)
class LejonController:
    """Pose feedback along the leg, ramped speed references, a stop that anticipates the coast."""

    profile: DriveParameters
    name: ControllerName = "lejon"
    levels: FloatArray = field(init=False, repr=False, compare=False)
    model: FloatArray = field(init=False, repr=False, compare=False)
    """v(p) of eq. 1.3.4 at each level, ticks per time base: the plant the speeds are inverted through."""

    def __post_init__(self) -> None:
        p = self.profile
        levels = np.arange(p.power_min, p.power_max + 1, dtype=np.float64)
        object.__setattr__(self, "levels", levels)
        object.__setattr__(self, "model", _ppt1(p, levels))

    def outputs(
        self,
        legs: LegArrays,
        power: IntArray,
        direction: IntArray,
        pose: tuple[FloatArray, FloatArray, FloatArray],
        d: IntArray,
        progress: IntArray,
        stopped: BoolArray,
        fresh: BoolArray,
        state: LejonState,
        mask: BoolArray,
    ) -> LejonOutputs:
        """One sample: local pose and this sample's direction-normalised ticks → motor outputs."""
        p, c = self.profile, self.profile.control
        k = Constants.of(p)
        tb = p.time_base_ms / 1000.0
        axle, tpc = p.axle_cm, k.tpc

        # The pose in the leg's commanded frame, mirrored into canonical form.
        x0, y0, t0 = legs.start[:, 0], legs.start[:, 1], legs.start[:, 2]
        x, y, theta = pose
        gx = x0 + np.cos(t0) * x - np.sin(t0) * y
        gy = y0 + np.sin(t0) * x + np.cos(t0) * y
        gt = t0 + theta
        mx, my = legs.mirror_x, legs.mirror_y
        cx, cy, ct = mx * gx, my * gy, mx * my * gt
        swap = (legs.kind == CURVE) & (my < 0)
        prog = np.where(swap[:, None], progress[:, ::-1], progress).astype(np.float64)
        moved = np.where(swap[:, None], d[:, ::-1], d).astype(np.float64)

        # Progress: the remaining path s (cm), the heading at its end, the ideal heading here.
        is_curve, is_rotate = legs.kind == CURVE, legs.kind == ROTATE
        radius = np.where(is_curve, legs.size, 1.0)
        # the angle swept about the centre (0, R), unwrapped near the heading (tangent to the arc)
        polar = np.arctan2(cx, radius - cy)
        swept = np.where(is_curve, ct + (polar - ct + np.pi) % (2.0 * np.pi) - np.pi, 0.0)
        remaining = np.where(is_curve, radius * (legs.angle - swept), legs.size - cx)
        goal_heading = np.where(is_curve, legs.angle, 0.0)
        lateral = np.where(is_curve, radius - np.hypot(cx, radius - cy), cy)
        # Each wheel's remaining ticks so the leg ends on its pose and heading (the target-tick
        # check of table 1.2, recomputed from the pose every sample).
        turn = (goal_heading - ct) * axle / 2.0
        left = (remaining - turn) * tpc
        right = (remaining + turn) * tpc
        # ROTATE: the heading left to turn, shared so the axle midpoint stays where it is.
        spin = (legs.size - ct) * axle / 2.0 * tpc
        balance = (prog[:, 1] - prog[:, 0]) / 2.0
        left = np.where(is_rotate, spin + balance, left)
        right = np.where(is_rotate, spin - balance, right)
        remaining_ticks = np.stack([left, right], axis=1)

        # The observer: the speed each wheel will have, from the ticks it just counted.
        observed = np.where(fresh[:, None], moved, state.speed + c.observer_gain * (moved - state.speed))
        coast = np.maximum(observed / tb - c.coast_floor, 0.0) * c.coast_ms / 1000.0
        stop_after = np.floor(remaining_ticks - coast + 0.5).astype(np.int64)
        reached = stop_after <= 0

        # Speed references: the wheel with the most ticks left leads, on a ramp up from rest; the
        # other follows in proportion (both arrive together, which turns the heading to the aim
        # and keeps the wheels in step). No ramp down: the stop anticipates the coasting, and a
        # ramp before the target measured no better and slower (benchmarks/lejon_ablation.py).
        levels, model = self.levels, self.model
        cap = np.clip(power.max(axis=1), p.power_min, p.power_max)
        top = model[cap - p.power_min]
        ahead = np.maximum(remaining_ticks - coast, 0.0)
        lead = ahead.max(axis=1)
        rising = observed.max(axis=1) + c.accel * tb * tb
        cruise = np.where(is_rotate, top, top * c.headroom)
        pace = np.minimum(cruise, rising)
        refs = pace[:, None] * ahead / np.maximum(lead, 1e-9)[:, None]
        # The heading loop: the path's heading here, turned back towards the path by the
        # cross-track error, steered out over `heading_time_ms`; it fades out near the target.
        limit = math.radians(c.lateral_limit_deg)
        aim = swept - np.clip(np.arctan(c.lateral_gain * lateral), -limit, limit)
        fade = np.clip(remaining / c.lookahead_cm - 1.0, 0.0, 1.0) * ~is_rotate
        steer = (aim - ct) * axle * tpc * p.time_base_ms / c.heading_time_ms
        drift = (observed[:, 1] - observed[:, 0]) - (refs[:, 1] - refs[:, 0])  # beyond the path's
        steer = (steer - c.heading_damping * drift) * fade
        refs = refs + np.stack([-steer / 2.0, steer / 2.0], axis=1)
        # A wheel whose partner is stopped drives to its own target alone.
        refs = np.where(stopped.any(axis=1, keepdims=True), np.where(ahead > 0, top[:, None], 0.0), refs)

        # Power levels: the lag inverted (over two time bases: gentle enough for a quantised
        # speed), the PPT1 curve inverted, the fraction carried on; never above the figure's level.
        lag = 1.0 - math.exp(-2.0 * p.time_base_ms / c.motor_lag_ms)
        demand = observed + (refs - observed) / lag
        level = np.interp(demand, model, levels, left=p.power_min - 1.0, right=float(p.power_max))
        below = demand < model[0]
        share = np.clip(demand / max(model[0], 1e-9), 0.0, 1.0)  # of the lowest level, else float
        level = np.where(below, p.power_min - 1.0 + share, level)
        carry = np.where(fresh[:, None], 0.0, state.carry)
        chosen = np.clip(np.floor(level + carry + 0.5), p.power_min - 1, cap[:, None])
        carry = np.clip(level + carry - chosen, -1.0, 1.0)
        chosen = chosen.astype(np.int64)
        brake = demand < -model[0]

        if swap.any():
            chosen = np.where(swap[:, None], chosen[:, ::-1], chosen)
            stop_after = np.where(swap[:, None], stop_after[:, ::-1], stop_after)
            reached = np.where(swap[:, None], reached[:, ::-1], reached)
            brake = np.where(swap[:, None], brake[:, ::-1], brake)
            observed = np.where(swap[:, None], observed[:, ::-1], observed)
            carry = np.where(swap[:, None], carry[:, ::-1], carry)
        state.speed = np.where(mask[:, None], observed, state.speed)
        state.carry = np.where(mask[:, None], carry, state.carry)
        forward = drive_mode(direction, p.motors_reversed)
        mode = np.where(brake, STOP, np.where(chosen < p.power_min, FLOAT, forward))
        out_power = np.where(mode == forward, chosen, 0)
        return LejonOutputs(
            mode.astype(np.int64), out_power.astype(np.int64), np.maximum(stop_after, 0), reached
        )


def _ppt1(profile: DriveParameters, levels: FloatArray) -> FloatArray:
    """v(p) of eq. 1.3.4 in ticks per the profile's time base."""
    m = profile.ppt1
    ks = m.ks * profile.time_base_ms / m.ks_time_base_ms
    return np.asarray(ks * (1.0 - (1.0 - m.tv / m.t1) * np.exp(-levels / m.t1)), dtype=np.float64)
