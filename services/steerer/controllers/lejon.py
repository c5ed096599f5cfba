"""The `lejon` controller: steer each leg to its commanded end pose, and stop on it.

The 2006 controller regulates the drift velocity (eq. 1.3.2) and brakes each wheel when its
count reaches the target, so everything the odometry learns along the way is wasted: a heading
error stays, the coasting after the brake (report 4.2.2) carries the robot past. This controller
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

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from lejon_bus.kinematics import Constants, FloatArray
from lejon_bus.odometry import PoseArrays
from schemas.profile import ControllerName, DriveParameters
from schemas.steer import SteeringParameters
from services import kernel_threads
from services.codes import CURVE, ROTATE, TRANSLATE, BoolArray, IntArray
from services.kernel_threads import chunked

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
class LejonController:
    """Pose feedback along the leg, ramped speed references, a stop that anticipates the coast."""

    profile: DriveParameters
    name: ControllerName = "lejon"
    model: FloatArray = field(init=False, repr=False, compare=False)
    """v(p) of eq. 1.3.4 at each level, ticks per time base: the plant the speeds are inverted through."""
    _params: FloatArray = field(init=False, repr=False, compare=False)
    _kernel: Any = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        from services.steerer.controllers import (
            lejon_kernel,  # numba takes 0.4 s to import: only a steerer pays it
        )

        p, c = self.profile, self.profile.control
        levels = np.arange(p.power_min, p.power_max + 1, dtype=np.float64)
        object.__setattr__(self, "model", _ppt1(p, levels))
        object.__setattr__(self, "_kernel", lejon_kernel)
        tb = p.time_base_ms / 1000.0
        params = [
            p.axle_cm,
            Constants.of(p).tpc,
            tb,
            c.observer_gain,
            c.coast_floor,
            c.coast_ms / 1000.0,
            c.accel * tb * tb,  # ticks per time base, per time base
            c.headroom,
            c.lateral_gain,
            math.radians(c.lateral_limit_deg),
            c.lookahead_cm,
            p.time_base_ms / c.heading_time_ms,
            c.heading_damping,
            1.0 - math.exp(-2.0 * p.time_base_ms / c.motor_lag_ms),  # two time bases: gentle
        ]
        object.__setattr__(self, "_params", np.array(params, dtype=np.float64))

    def step(
        self,
        raw: IntArray,
        mask: BoolArray,
        sign: int,
        constants: Constants,
        seed_odometry: bool,
        done: BoolArray,
        started: BoolArray,
        last: IntArray,
        travel: IntArray,
        pose: PoseArrays,
        time_base: IntArray,
        stopped: BoolArray,
        fresh: BoolArray,
        error: FloatArray,
        legs: LegArrays,
        direction: IntArray,
        power: IntArray,
        state: LejonState,
        mode_out: IntArray,
        power_out: IntArray,
        stop_after_out: IntArray,
        finished_out: BoolArray,
    ) -> None:
        """One sample of the steerer engine's N robots under this controller, the engine's state
        (done … error) and `state` updated in place (the arithmetic, robot by robot, is
        `lejon_kernel.step`; `SteererEngine.step` says what each array is)."""
        p = self.profile
        odometry = np.array(
            [constants.left_scale, constants.right_scale, constants.tpc, constants.axle_cm], dtype=np.float64
        )
        threads = len(fresh) >= kernel_threads.PARALLEL_ROBOTS
        with chunked() if threads else contextlib.nullcontext():
            (self._kernel.step_parallel if threads else self._kernel.step)(
                raw, mask, sign, odometry, seed_odometry, done, started, last, travel,
                pose.x, pose.y, pose.theta, time_base, stopped, fresh, error,
                legs.kind, legs.size, legs.angle, legs.mirror_x, legs.mirror_y, legs.start, direction, power,
                state.speed, state.carry, self.model, self._params, p.power_min, p.power_max,
                p.motors_reversed, p.stop == "sample", mode_out, power_out, stop_after_out, finished_out,
            )  # fmt: skip


def _ppt1(profile: DriveParameters, levels: FloatArray) -> FloatArray:
    """v(p) of eq. 1.3.4 in ticks per the profile's time base."""
    m = profile.ppt1
    ks = m.ks * profile.time_base_ms / m.ks_time_base_ms
    return np.asarray(ks * (1.0 - (1.0 - m.tv / m.t1) * np.exp(-levels / m.t1)), dtype=np.float64)
