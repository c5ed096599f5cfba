"""The 2006 report's Steerer + PIDController as a pure, reactive core: one sample in, one command out.

It is the N = 1 facade over `SteererEngine` and adds what one robot on the bus needs: the figure's
identity, the phases set up / moving / paused, and the wire messages.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import Enum

import numpy as np

from lejon_bus.odometry import OdometryMethod
from schemas.common import Pose, WheelPair
from schemas.profile import ControllerName, DriveParameters
from schemas.rcx import MotorCommand, MotorOutput, SensorSample
from schemas.steer import SteeringFinished, SteeringParameters, SteerOdometry
from services.codes import MODES, IntArray
from services.steerer.controllers.drift import make_controller
from services.steerer.controllers.lejon import LejonController
from services.steerer.engine import FigureArrays, SteererEngine


class SteererStateError(RuntimeError):
    """A steer command that does not fit the steerer's phase (report 3.1 exceptions)."""


class SteererBusy(SteererStateError):
    """`setup` while a figure is moving or paused: cancel it first."""

    def __init__(self, active: tuple[str, int]) -> None:
        super().__init__(f"figure {active[1]} of {active[0]!r} is still active: cancel it first")
        self.active = active


class Phase(Enum):
    IDLE = "idle"
    SETUP = "setup"
    MOVING = "moving"
    PAUSED = "paused"


@dataclass(frozen=True)
class SteerStep:
    command: MotorCommand
    """seq == sample.seq, always (the RCX waits for it in lockstep)."""
    odometry: SteerOdometry | None
    """While a figure is moving: local pose, ticks, drift error."""
    finished: SteeringFinished | None
    """Once, on the sample the figure ends."""


_FLOAT = MotorOutput("float")
_STOP = MotorOutput("stop")


class SteererCore:
    def __init__(
        self,
        profile: DriveParameters,
        controller: ControllerName | None = None,
        odometry: OdometryMethod = OdometryMethod.ARC,
    ) -> None:
        self.profile = profile
        self.controller = controller
        self._engine = SteererEngine(profile, 1, odometry)
        self._phase = Phase.IDLE
        self._figure: tuple[str, int] | None = None
        self._idle = (_FLOAT, _FLOAT)
        self._paused_at: int | None = None
        """The first sample answered while paused: the motors floated from there (realtime)."""
        self._resuming = False
        self._last_time_ms: float | None = None
        """The time of the last sample stepped: the interval to the next is the real one."""

    @property
    def active(self) -> tuple[str, int] | None:
        """(command_id, figure_index) of the figure set up, moving or paused."""
        return self._figure if self._phase is not Phase.IDLE else None

    @property
    def phase(self) -> Phase:
        return self._phase

    def setup(
        self,
        command_id: str,
        figure_index: int,
        params: SteeringParameters,
        controller: ControllerName | None = None,
    ) -> None:
        """Arm a figure (state SETUP); replaces a figure that is set up but not started."""
        if self._phase in (Phase.MOVING, Phase.PAUSED) and self._figure is not None:
            raise SteererBusy(self._figure)
        chosen = make_controller(self.profile, controller or self.controller)
        if isinstance(chosen, LejonController) and params.reference is None:
            raise SteererStateError("setup: params.reference is missing: the lejon controller steers on it")
        self._engine.start(FigureArrays.of([params]), chosen)
        self._resuming = False
        self._figure = (command_id, figure_index)
        self._phase = Phase.SETUP

    def move(self) -> None:
        """Start the set-up figure (on the next sample) or resume the paused one."""
        if self._phase is Phase.PAUSED:
            self._resuming = True
        elif self._phase is not Phase.SETUP:
            raise SteererStateError(f"move: no figure is set up or paused (phase {self._phase.value})")
        self._phase = Phase.MOVING

    def pause(self) -> None:
        """Motors float, the controller is frozen, the remaining ticks are kept."""
        if self._phase is not Phase.MOVING:
            raise SteererStateError(f"pause: no figure is moving (phase {self._phase.value})")
        self._phase = Phase.PAUSED
        self._idle = (_FLOAT, _FLOAT)
        self._paused_at = None

    def cancel(self) -> None:
        """Motors stop (brake), the figure is dropped."""
        self._phase = Phase.IDLE
        self._figure = None
        self._idle = (_STOP, _STOP)

    def rebase(self, sample: SensorSample) -> None:
        """The RCX restarted: its counts start again, so a running figure counts on from this
        sample's (the ticks between its last sample and the restart are unknown)."""
        self._engine.last = np.where(
            self._engine.started[:, None],
            np.array([[sample.ticks_left, sample.ticks_right]], dtype=np.int64),
            self._engine.last,
        )

    def _span(self, sample: SensorSample) -> float:
        """How many time bases lie between the last sample stepped and this one, by the samples'
        own times (hardware: when the counts were read): 2 after a dropped sample, 1.4 after a
        late read. Bounded to [0.25, 4]: a clock that jumped is not believed."""
        last, self._last_time_ms = self._last_time_ms, sample.time_ms
        if last is None or sample.time_ms <= last:
            return 1.0
        return min(4.0, max(0.25, (sample.time_ms - last) / self.profile.time_base_ms))

    def on_sample(self, sample: SensorSample) -> SteerStep:
        if self._phase is not Phase.MOVING or self._figure is None:
            self._last_time_ms = sample.time_ms
            if self._phase is not Phase.PAUSED:
                return SteerStep(MotorCommand(sample.seq, self._idle, idle=True), None, None)
            if self._paused_at is None:
                self._paused_at = sample.seq
            raw = np.array([[sample.ticks_left, sample.ticks_right]], dtype=np.int64)
            limit = _stop_after(self._engine.stop_after_at(raw)[0])
            return SteerStep(MotorCommand(sample.seq, self._idle, idle=True, stop_after=limit), None, None)
        if self._resuming:
            # The motors restart from rest only if the RCX stepped on a floating answer; in
            # lockstep it held the sample, and the figure goes on as if never paused.
            if self._paused_at is not None and sample.seq > self._paused_at:
                self._engine.resume()
            self._resuming = False
        raw = np.array([[sample.ticks_left, sample.ticks_right]], dtype=np.int64)
        span = self._span(sample)
        lejon = self._engine.lejon
        if span != 1.0:
            lejon.speed *= span  # the observer compares like with like: ticks over this real interval
        out = self._engine.step(raw, np.ones(1, dtype=np.bool_))
        if span != 1.0:
            lejon.speed /= span  # and keeps ticks per nominal time base
        motors = (
            MotorOutput(MODES[int(out.mode[0, 0])], int(out.power[0, 0])),
            MotorOutput(MODES[int(out.mode[0, 1])], int(out.power[0, 1])),
        )
        engine = self._engine
        command_id, index = self._figure
        pose = Pose(
            float(engine.pose.x[0]), float(engine.pose.y[0]), math.degrees(float(engine.pose.theta[0]))
        )
        ticks = WheelPair(int(engine.travel[0, 0]), int(engine.travel[0, 1]))
        time_base = int(engine.time_base[0])
        counts = WheelPair(sample.ticks_left, sample.ticks_right)
        error = float(out.error[0])
        odometry = SteerOdometry(
            sample.seq, command_id, index, time_base, pose, ticks, error, counts, sample.epoch
        )
        finished = None
        if out.finished[0]:
            finished = SteeringFinished(sample.seq, command_id, index, time_base, pose, ticks)
            self._phase = Phase.IDLE
            self._figure = None
            self._idle = (_FLOAT, _FLOAT)
        command = MotorCommand(sample.seq, motors, stop_after=_stop_after(out.stop_after[0]))
        return SteerStep(command, odometry, finished)


def _stop_after(limit: IntArray) -> WheelPair | None:
    """The engine's per-wheel limits on the wire; −1 (the sample stop rule) is no limit."""
    return WheelPair(int(limit[0]), int(limit[1])) if (limit >= 0).all() else None
