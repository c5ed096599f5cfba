"""The simulated RCX for one robot: the N = 1 facade over `RcxSimBatch`, in wire messages."""

from __future__ import annotations

import math

import numpy as np

from lejon_bus.errors import InvalidInput
from schemas.common import Pose, WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, RcxFault, SensorSample, TruthPose
from services.codes import MODES, IntArray
from services.rcx_sim.physics import RcxSimBatch

KEPT_SAMPLES = 16


class RcxSimCore:
    """Deterministic for a seed; `noise=False` is the ideal robot (quantisation and inertia only)."""

    def __init__(
        self, profile: DriveParameters, seed: int = 0, noise: bool = True, epoch: int = 0, stream: int = 0
    ) -> None:
        """`epoch`: the boot epoch every sample announces (the adapter draws one per start);
        `stream`: the slip noise (RcxSimBatch)."""
        self.profile = profile
        self.epoch = epoch
        self.fault = RcxFault()
        """Injected faults (`rcx/fault`); `blocked` acts here, the others in the service."""
        self._batch = RcxSimBatch(profile, [seed], noise, stream)
        self._raw = self._batch.raw()[0]
        """The raw counts now (they change only in `step`)."""
        self._counts: dict[int, IntArray] = {0: self._raw}
        """Raw counts of the recent samples: `stop_after` counts from the sample it answers."""

    @property
    def seq(self) -> int:
        return self._batch.seq

    def sample(self) -> SensorSample:
        """The current sample k (k = 0 at power-on)."""
        raw = self._raw
        return SensorSample(self._batch.seq, self._batch.time_ms, int(raw[0]), int(raw[1]), self.epoch)

    def step(self, command: MotorCommand) -> SensorSample:
        """Apply the command for one time base → sample k+1. A bad power level changes nothing."""
        p = self.profile
        for i, out in enumerate(command.motors):
            if out.mode in ("forward", "backward") and not p.power_min <= out.power <= p.power_max:
                raise InvalidInput(
                    f"motors[{i}].power", f"must be a power level from {p.power_min} to {p.power_max}"
                )
        limit = command.stop_after
        if limit is not None and min(limit.left, limit.right) < 0:
            raise InvalidInput("stop_after", "ticks must be >= 0")
        mode = np.array([[MODES.index(m.mode) for m in command.motors]], dtype=np.int64)
        power = np.array([[m.power for m in command.motors]], dtype=np.int64)
        b = self._batch
        fault = self.fault
        b.stalled[0] = (fault.stalled == "left", fault.stalled == "right")
        if b.gain[0, 0] != b.nominal_gain[0, 0] * fault.battery:
            b.sag(np.array([fault.battery]))
        # blocked: the time base passes, nothing turns (the kernel updates the state in place)
        held = None
        if self.fault.blocked:
            held = (
                b.wheel.copy(),
                b.sensor.copy(),
                b.counted.copy(),
                b.shown.copy(),
                b.x.copy(),
                b.y.copy(),
                b.theta.copy(),
            )
        self._raw = b.step(mode, power, None if limit is None else self._remaining(command.seq, limit))[0]
        if held is not None:
            b.wheel, b.sensor, b.counted, b.shown, b.x, b.y, b.theta = held
            b.speed = np.zeros_like(b.speed)
            self._raw = b.raw()[0]
        self._counts[self._batch.seq] = self._raw
        self._counts.pop(self._batch.seq - KEPT_SAMPLES, None)
        return self.sample()

    def _remaining(self, seq: int, limit: WheelPair) -> IntArray:
        """`stop_after` of sample `seq` as ticks left from now (a command may be applied again when
        the next one is late); a sample too old to know has nothing left: brake."""
        then = self._counts.get(seq)
        if then is None:
            return np.zeros((1, 2), dtype=np.int64)
        counted = np.abs(self._raw - then)
        left = np.array([limit.left, limit.right], dtype=np.int64)
        if self.profile.drive == "ddd":
            total = max(int(left.sum() - counted.sum()), 0)
            return np.array([[total, 0]], dtype=np.int64)
        return np.asarray(np.maximum(left - counted, 0), dtype=np.int64).reshape(1, 2)

    def truth(self) -> TruthPose:
        """The exact pose of the axle midpoint now, global, heading unwrapped."""
        b = self._batch
        pose = Pose(float(b.x[0]), float(b.y[0]), math.degrees(float(b.theta[0])))
        return TruthPose(b.seq, b.time_ms, pose)
