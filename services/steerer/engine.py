"""The steerer's periodic task (report 3.3.2 `Steerer`) for a batch of N robots at once.

Per sample: odometry (1.3.2), target-tick check, drift error (eq. 1.3.2), controller, actuation.
Pure and deterministic: arrays in, arrays out; `SteererCore` is its N = 1 facade.

How a figure ends ("bei Übereinstimmung der gemessenen Ticks mit den Zielticks", the 2006 report's 3.1):
each command tells the brick how many ticks each wheel has left to its target G (`stop_after`),
and the brick brakes that wheel's motor on the tick it gets there, not on the next sample (the
RotationNavigator's polling loop did the same). The profile's `stop = "sample"` is the 2006
Steerer's timer instead: a wheel is braked on the first sample at or past G, up to one time
base's ticks late, by where the sample falls. From the first sample that shows a wheel at its
target, the steerer keeps it braked, the controller is frozen and the other wheel keeps its
set-up power until it reaches its own target (drift control is meaningless with one wheel
stopped). A DDD cannot stop one wheel alone: both motors brake when the wheels' summed progress
reaches the summed targets. The figure is finished on the first sample after both wheels are
braked that shows no tick change: the coasting belongs to the figure's odometry.

The `lejon2006` controller carries the profile's reading of the 2006 Steerer (`[steerer2006]`,
docs/tools/calibrate.md), which the engine applies: `figure_end = "first"` brakes both motors on the
first sample that shows a wheel at its target (under the `tick` rule the brick brakes that wheel
on its tick and the other one follows on that sample); `below_power_min = "clamp"` keeps
Algorithm 1's levels within power_min..power_max instead of floating a motor; `level_tie =
"highest"` raises a curve's inner set-up level to the highest level below P_max with the same
nominal speed; `odometry = "seed"` computes the pose as 1.3.2 prints it; `setpoint = "levels"`
takes v_d* from the velocity vector at the set-up levels; `figure_end = "reference"` brakes both
motors when the unregulated wheel (Algorithm 1's reference) reaches its target, `figure_end =
"sum"` when the wheels' summed progress reaches the summed targets (the rule a DDD has anyway).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from lejon_bus.kinematics import Constants, FloatArray
from lejon_bus.odometry import OdometryMethod, PoseArrays, odometry_step
from schemas.common import WheelPair
from schemas.profile import DriveParameters, Steerer2006
from schemas.steer import SteeringParameters
from services.codes import FLOAT, STOP, BoolArray, IntArray
from services.steerer.actuation import (
    algorithm1,
    ddd_levels,
    ddd_secondary,
    drive_mode,
    signed_to_outputs,
)
from services.steerer.controllers.drift import Controller, Lejon2006, PidState
from services.steerer.controllers.lejon import LegArrays, LejonController, LejonState


@dataclass(frozen=True)
class FigureArrays:
    """Steering parameters (table 1.2) of N robots; `base` are the set-up motor levels."""

    target: IntArray
    direction: IntArray
    power: IntArray
    setpoint: FloatArray
    legs: LegArrays | None = None
    """The legs' ideal paths, when every figure has a reference (the `lejon` controller's input)."""

    @classmethod
    def of(cls, params: Sequence[SteeringParameters]) -> FigureArrays:
        """The arrays of `params`; a parameter object given for many robots is converted once."""
        rows: dict[int, int] = {}
        index = np.array([rows.setdefault(id(p), len(rows)) for p in params], dtype=np.int64)
        if len(rows) < len(params):
            unique = cls._of(list({id(p): p for p in params}.values()))
            legs = unique.legs
            return cls(
                unique.target[index],
                unique.direction[index],
                unique.power[index],
                unique.setpoint[index],
                None
                if legs is None
                else LegArrays(*(getattr(legs, f)[index] for f in LegArrays.__dataclass_fields__)),
            )
        return cls._of(params)

    @classmethod
    def _of(cls, params: Sequence[SteeringParameters]) -> FigureArrays:
        n = len(params)
        return cls(
            np.array([[p.target_ticks.left, p.target_ticks.right] for p in params], dtype=np.int64).reshape(
                n, 2
            ),
            np.array([[p.direction.left, p.direction.right] for p in params], dtype=np.int64).reshape(n, 2),
            np.array([[p.power.left, p.power.right] for p in params], dtype=np.int64).reshape(n, 2),
            np.array([p.drift_setpoint for p in params], dtype=np.float64).reshape(n),
            LegArrays.of(params) if n and all(p.reference is not None for p in params) else None,
        )


@dataclass(frozen=True)
class EngineStep:
    """Motor outputs for the next time base and what this sample showed (all shape (N,…))."""

    mode: IntArray
    power: IntArray
    error: FloatArray
    finished: BoolArray
    stop_after: IntArray
    """Per wheel: the brick brakes the motor by itself after this many more ticks (−1: no limit)."""


class SteererEngine:
    """Steers N robots through one figure each; robots outside `mask` are left untouched."""

    def __init__(
        self, profile: DriveParameters, n: int, odometry: OdometryMethod = OdometryMethod.ARC
    ) -> None:
        self.profile = profile
        self.n = n
        self.odometry = odometry
        self.constants = Constants.of(profile)
        self._sign = -1 if profile.sensors_count_backward else 1
        self.reading = Steerer2006()
        """The 2006 Steerer's reading of the running controller (the defaults for any but lejon2006)."""
        self.start(FigureArrays.of([]) if n == 0 else _still(n), None)

    def start(
        self,
        figure: FigureArrays,
        controller: Controller | LejonController | None,
        rows: IntArray | None = None,
    ) -> None:
        """Arm a new figure for every robot, or for the robots `rows` only (`figure` then holds
        theirs, in that order; the others go on); it starts on the next sample given to `step`."""
        n = self.n if rows is None else len(rows)
        self.reading = controller.reading if isinstance(controller, Lejon2006) else Steerer2006()
        if self.profile.drive == "ddd":
            params = [_params_row(figure, i) for i in range(n)]
            base = np.array([ddd_levels(p, self.profile) for p in params], dtype=np.int64).reshape(n, 2)
        elif self.reading.level_tie == "highest":
            base = highest_tie_levels(figure.power, self.profile)
        else:
            base = figure.power.copy()
        if self.profile.drive == "dd" and self.reading.setpoint == "levels":
            figure = replace(figure, setpoint=levels_setpoint(base, self.profile))
        self.controller = controller
        if rows is None:
            n = self.n
            self.figure, self.base = figure, base
            self.pid = PidState.zeros(n)
            self.lejon = LejonState.zeros(n)
            self.pose = PoseArrays.zeros(n)
            self.travel = np.zeros((n, 2), dtype=np.int64)
            self.last = np.zeros((n, 2), dtype=np.int64)
            self.stopped = np.zeros((n, 2), dtype=np.bool_)
            self.done = np.zeros(n, dtype=np.bool_)
            self.started = np.zeros(n, dtype=np.bool_)
            self.fresh = np.ones(n, dtype=np.bool_)
            self.time_base = np.zeros(n, dtype=np.int64)
            self.error = np.zeros(n)
            return
        old = self.figure
        if (figure.legs is None) != (old.legs is None):
            raise ValueError("reference: every figure of a batch has a leg reference, or none has")
        for name in ("target", "direction", "power", "setpoint"):
            getattr(old, name)[rows] = getattr(figure, name)
        if figure.legs is not None and old.legs is not None:
            for name in LegArrays.__dataclass_fields__:
                getattr(old.legs, name)[rows] = getattr(figure.legs, name)
        self.base[rows] = base
        for array, value in (
            (self.pid.integral, 0.0),
            (self.pid.previous, 0.0),
            (self.lejon.speed, 0.0),
            (self.lejon.carry, 0.0),
            (self.pose.x, 0.0),
            (self.pose.y, 0.0),
            (self.pose.theta, 0.0),
            (self.travel, 0),
            (self.stopped, False),
            (self.done, False),
            (self.started, False),
            (self.fresh, True),
            (self.time_base, 0),
            (self.error, 0.0),
        ):
            array[rows] = value

    def resume(self, mask: BoolArray | None = None) -> None:
        """After a pause the motors restart from rest: the next sample runs no PID step."""
        self.fresh = np.ones(self.n, dtype=np.bool_) if mask is None else self.fresh | mask

    def step(self, raw: IntArray, mask: BoolArray) -> EngineStep:
        """One sample: raw cumulative counts (N, 2) → motor outputs for the next time base."""
        if isinstance(self.controller, LejonController):
            return self._lejon_step(self.controller, raw, mask)
        mask = mask & ~self.done
        fig = self.figure
        first = ~self.started
        each = _pairs(mask)  # (N, 2): numpy's where broadcasts a (N, 1) mask 4× slower
        last = np.where(_pairs(first), raw, self.last)
        d = np.where(each, self._sign * (raw - last), 0)
        self.last = np.where(each, raw, self.last)
        self.travel = self.travel + d
        method = OdometryMethod.SEED if self.reading.odometry == "seed" else self.odometry
        pose = odometry_step(self.pose, d[:, 0], d[:, 1], self.constants, method)
        self.pose = PoseArrays(
            *(np.where(mask, new, old) for new, old in zip(_xyt(pose), _xyt(self.pose), strict=True))
        )
        self.time_base = np.where(mask & self.started, self.time_base + 1, self.time_base)
        self.started = self.started | mask

        was_stopped = self.stopped
        progress = fig.direction * self.travel
        if self.profile.drive == "ddd":
            reached = (progress.sum(axis=1) >= fig.target.sum(axis=1))[:, None] & np.ones((1, 2), np.bool_)
        else:
            reached = self._reached(progress)
            if self.reading.figure_end == "first":  # the 2006 Steerer: one wheel there stops both
                reached = reached.any(axis=1, keepdims=True) & np.ones((1, 2), np.bool_)
        self.stopped = np.where(each, was_stopped | reached, was_stopped)

        # eq. 1.3.2 on direction-normalised ticks: e = v_d* − (D_r dT_r − D_l dT_l)
        drift = fig.direction[:, 1] * d[:, 1] - fig.direction[:, 0] * d[:, 0]
        steering = mask & ~self.fresh & ~(self.stopped[:, 0] | self.stopped[:, 1])
        error = np.where(steering, fig.setpoint - drift, 0.0)
        dp = np.zeros(self.n)
        if self.controller is not None:
            dp = np.where(
                steering, self.controller.offset(error, self.pid, self._operating_power(), steering), 0.0
            )
        self.error = np.where(mask, error, self.error)
        mode, power = self._outputs(dp)
        braked = self.stopped | ~each
        mode = np.where(braked, STOP, mode)
        power = np.where(braked, 0, power)

        finished = mask & _both(was_stopped) & _both(d == 0)
        self.done = self.done | finished
        self.fresh = np.where(mask, False, self.fresh)
        return EngineStep(mode, power, self.error.copy(), finished, self._stop_after(progress, braked))

    def _lejon_step(self, controller: LejonController, raw: IntArray, mask: BoolArray) -> EngineStep:
        """The `lejon` controller decides outputs and stops from the pose; the whole sample, the
        rules every controller shares included (the odometry, a stopped wheel stays braked, the
        figure ends when both wheels are braked and the sample shows no tick change), is one
        compiled loop over robots (`lejon_kernel.step`), in place on the engine's arrays."""
        fig = self.figure
        if fig.legs is None:
            raise ValueError("reference: the lejon controller needs a leg reference for every figure")
        mode = np.empty((self.n, 2), dtype=np.int64)
        power = np.empty((self.n, 2), dtype=np.int64)
        stop_after = np.empty((self.n, 2), dtype=np.int64)
        finished = np.empty(self.n, dtype=np.bool_)
        controller.step(
            np.ascontiguousarray(raw, dtype=np.int64), np.ascontiguousarray(mask), self._sign, self.constants,
            self.odometry is OdometryMethod.SEED,
            self.done, self.started, self.last, self.travel, self.pose, self.time_base, self.stopped,
            self.fresh, self.error, fig.legs, fig.direction, fig.power, self.lejon, mode, power,
            stop_after, finished,
        )  # fmt: skip
        return EngineStep(mode, power, self.error.copy(), finished, stop_after)

    def stop_after_at(self, raw: IntArray) -> IntArray:
        """`stop_after` for a sample that is not stepped (paused): a wheel that coasts into its
        target while the motors float is braked there too. Changes nothing."""
        d = np.where(self.started[:, None], self._sign * (raw - self.last), 0)
        progress = self.figure.direction * (self.travel + d)
        reached = self._reached(progress) if self.profile.drive == "dd" else progress >= self.figure.target
        return self._stop_after(progress, self.stopped | reached)

    def _reached(self, progress: IntArray) -> BoolArray:
        """Per wheel of a DD, at its figure's end by the reading's `figure_end`: each wheel at its
        own target (`each`, and `first` before it brakes the other), both once the reference
        wheel is at its target (`reference`) or once the summed progress reaches the summed
        targets (`sum`)."""
        fig = self.figure
        reached: BoolArray = progress >= fig.target
        if self.reading.figure_end == "reference":  # the unregulated wheel there stops both
            ref = self._reference_wheel()
            return np.take_along_axis(reached, ref[:, None], axis=1) & np.ones((1, 2), np.bool_)
        if self.reading.figure_end == "sum":  # the summed ticks at the summed targets stop both
            total: BoolArray = progress.sum(axis=1) >= fig.target.sum(axis=1)
            return total[:, None] & np.ones((1, 2), np.bool_)
        return reached

    def _stop_after(self, progress: IntArray, braked: BoolArray) -> IntArray:
        """Per wheel, the ticks left to its target, for the brick to brake on the tick (−1: none,
        the `sample` stop rule)."""
        if self.profile.stop == "sample":
            return np.full((self.n, 2), -1, dtype=np.int64)
        remaining = np.maximum(self.figure.target - progress, 0)
        if self.profile.drive == "ddd":
            total = np.maximum(self.figure.target.sum(axis=1) - progress.sum(axis=1), 0)
            remaining = np.stack([total, np.zeros_like(total)], axis=1)
            braked = braked.any(axis=1, keepdims=True) | np.zeros((1, 2), dtype=np.bool_)
        elif self.reading.figure_end == "reference":  # the regulated wheel runs on to the end
            regulated = np.arange(2)[None, :] != self._reference_wheel()[:, None]
            remaining = np.where(regulated, -1, remaining)
        elif self.reading.figure_end == "sum":  # no wheel's own count ends it: the sample does
            remaining = np.full_like(remaining, -1)
        return np.where(braked, 0, remaining)

    def _reference_wheel(self) -> IntArray:
        """The wheel Algorithm 1 does not regulate: the right (1) for v_d* >= 0, else the left (0)."""
        return np.where(self.figure.setpoint < 0, 0, 1).astype(np.int64)

    def _operating_power(self) -> FloatArray:
        """The regulated motor's set-up level: the operating point of eq. 1.3.5."""
        if self.profile.drive == "ddd":
            level = np.abs(self.base[:, 1])
            return np.asarray(np.maximum(level - 1, 0) + self.profile.power_min, dtype=np.float64)
        right = self.figure.setpoint < 0
        return np.where(right, self.base[:, 1], self.base[:, 0]).astype(np.float64)

    def _outputs(self, dp: FloatArray) -> tuple[IntArray, IntArray]:
        if self.profile.drive == "ddd":
            levels = ddd_secondary(self.base, dp, self.profile)
            return signed_to_outputs(levels, self.profile)
        power = algorithm1(self.base, self.figure.setpoint, dp, self.profile)
        if self.reading.below_power_min == "clamp":
            power = np.maximum(power, self.profile.power_min)
        mode = drive_mode(self.figure.direction, self.profile.motors_reversed)
        below = power < self.profile.power_min
        return np.where(below, FLOAT, mode), np.where(below, 0, power)


def levels_setpoint(base: IntArray, profile: DriveParameters) -> FloatArray:
    """v_d* = v(P_r) − v(P_l) from the velocity vector at the set-up levels (N, 2) of a DD
    (`setpoint = "levels"`): what the 2006 Steerer knew of the wheels' speeds.

    DIDI at P7, R = 50, inner at P3: 6 − 5 = 1 tick per time base (the ideal: 6 · 0.19 = 1.14);
    at P0 both wheels are at P0: 0; a TRANSLATE or ROTATE (equal levels): 0.
    """
    vector = np.asarray(profile.velocity_vector, dtype=np.float64)
    index = np.clip(base - profile.power_min, 0, len(vector) - 1)
    return np.asarray(vector[index[:, 1]] - vector[index[:, 0]], dtype=np.float64)


def highest_tie_levels(power: IntArray, profile: DriveParameters) -> IntArray:
    """Set-up levels (N, 2) with a curve's inner level raised to the highest level below P_max
    that has the same nominal speed (`level_tie = "highest"`); equal levels stay as they are.

    DIDI at P7, R = 50: v_l = 6 · 0.81 = 4.86, nearest speed 5 at P2 and P3 → P3.
    """
    vector = profile.velocity_vector
    out = power.copy()
    for i, (left, right) in enumerate(power.tolist()):
        if left == right:
            continue
        inner, top = (0, right) if left < right else (1, left)
        speed = vector[power[i, inner] - profile.power_min]
        same = [p for p in range(power[i, inner], top) if vector[p - profile.power_min] == speed]
        out[i, inner] = max(same)
    return out


def _pairs(value: BoolArray) -> BoolArray:
    """Each robot's value for both wheels, (N,) → (N, 2), as a contiguous array."""
    out = np.empty((len(value), 2), dtype=np.bool_)
    out[:, 0] = value
    out[:, 1] = value
    return out


def _both(pair: BoolArray) -> BoolArray:
    """Both of each robot's two values: `pair.all(axis=1)`, which numpy reduces 20× slower."""
    return pair[:, 0] & pair[:, 1]


def _xyt(pose: PoseArrays) -> tuple[FloatArray, FloatArray, FloatArray]:
    return pose.x, pose.y, pose.theta


def _still(n: int) -> FigureArrays:
    zeros = np.zeros((n, 2), dtype=np.int64)
    return FigureArrays(zeros, np.ones((n, 2), dtype=np.int64), zeros, np.zeros(n))


def _params_row(figure: FigureArrays, i: int) -> SteeringParameters:
    t, d, p = figure.target[i], figure.direction[i], figure.power[i]
    return SteeringParameters(
        WheelPair(int(t[0]), int(t[1])),
        WheelPair(int(d[0]), int(d[1])),
        WheelPair(int(p[0]), int(p[1])),
        float(figure.setpoint[i]),
    )
