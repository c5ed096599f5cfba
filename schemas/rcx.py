"""rcx-sim (or a hardware bridge) ↔ steerer: sensor samples, motor commands, ground truth."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.common import NonNegativeFloat, NonNegativeInt, Pose, WheelPair

MotorMode = Literal["forward", "backward", "stop", "float"]


class SensorSample(msgspec.Struct, frozen=True, forbid_unknown_fields=True, omit_defaults=True):
    """One time base of the RCX: cumulative raw counts of the two rotation sensors (`epoch` is
    left out of the JSON while 0)."""

    seq: NonNegativeInt
    time_ms: float
    """Simulated (or robot) time since power-on; a bridge: host monotonic time since it started, when
    the counts were read. The steerer takes the interval between samples from it, never from
    the nominal time base (hardware samples come late and irregular)."""
    ticks_left: int
    ticks_right: int
    """Raw counts as the sensors give them (counting backward where the profile says so)."""
    epoch: NonNegativeInt = 0
    """Boot epoch: a new value each time the RCX (the simulator or a brick's bridge) starts, when
    `seq`, the time and the counts start again; a steerer that sees a new one takes the counts
    as a new baseline. 0: not announced."""
    read_at_ms: NonNegativeFloat = 0.0
    """Host wall-clock time (Unix ms) at which a bridge read the counts: the middle of the read's
    round trip (a brick stamps nothing itself). 0: not given (the simulator)."""
    age_ms: NonNegativeFloat = 0.0
    """How old the counts were when the sample was published: publish time − `read_at_ms` (half
    the read's round trip plus the bridge's own work). 0: not given or fresh (the simulator)."""


class MotorOutput(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    mode: MotorMode
    power: NonNegativeInt = 0


class MotorCommand(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The answer to sample `seq`: outputs for the next time base.

    DD: motors = (left, right). DDD: motors = (primary, secondary).
    """

    seq: NonNegativeInt
    motors: tuple[MotorOutput, MotorOutput]
    idle: bool = False
    """The steerer has no figure to drive. In lockstep the RCX does not step past `seq` on an
    idle command: it waits (without timeout) for a non-idle command of the same `seq`, so that a
    figure starts on the same sample however long the drive-model took to send it."""
    stop_after: WheelPair | None = None
    """Ticks each wheel's sensor may still count after sample `seq` before the brick brakes that
    wheel's motor by itself, on the tick (a sensor listener; NXT/EV3: a tacho limit). DDD: both
    motors, once the two counts add up to the sum. None: the outputs hold for the whole time base."""


class TruthPose(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Ground truth of the simulator: the exact pose of the axle midpoint (simulator only)."""

    seq: NonNegativeInt
    time_ms: float
    pose: Pose


class RcxFault(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Faults injected into the simulated RCX on `rcx/fault` (simulator only), to rehearse failures.
    Each message replaces the previous one: `RcxFault()` clears them all."""

    blocked: bool = False
    """The robot is held (a wall, a hand): its wheels do not turn, the counts do not change."""
    stalled: Literal["left", "right"] | None = None
    """One motor is jammed and its wheel stands still (a DDD: the left = primary, right =
    secondary motor): the other wheel drives on, so the robot pivots about the stalled one."""
    battery: Annotated[float, msgspec.Meta(gt=0, le=1)] = 1.0
    """The battery sags: every motor's torque, hence its steady speed, times this."""
    delay_ms: Annotated[float, msgspec.Meta(ge=0, le=1000)] = 0.0
    """Realtime: each sample is published this much late."""
    drop: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.0
    """Realtime: the probability that a sample is not published at all (the clock goes on)."""


class RcxEvent(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Something the RCX did by itself, e.g. the deadman watchdog floating the motors, or a fault
    it applied (`fault`: the reason is the RcxFault now in force, as JSON)."""

    kind: Literal["deadman", "lockstep-timeout", "started", "stopped", "fault"]
    seq: NonNegativeInt
    reason: str = ""
