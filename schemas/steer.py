"""drive-model ↔ steerer (seed 3.3.4): steering parameters, setup/move/pause/cancel, finished."""

from __future__ import annotations

import msgspec

from schemas.common import NonNegativeInt, Pose, WheelPair
from schemas.profile import ControllerName


class SteeringParameters(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What the steerer needs to drive one figure (seed table 1.2)."""

    target_ticks: WheelPair
    """G_l, G_r >= 0: ticks each wheel must travel."""
    direction: WheelPair
    """D_l, D_r: +1 forward, −1 backward."""
    power: WheelPair
    """P_l, P_r: initial power levels."""
    drift_setpoint: float
    """v_d* = v_r − v_l in ticks per time base (direction-normalised ticks)."""


class SteerSetup(msgspec.Struct, frozen=True, tag="setup", tag_field="type", forbid_unknown_fields=True):
    command_id: str
    figure_index: NonNegativeInt
    params: SteeringParameters
    controller: ControllerName | None = None
    """None: the profile's controller."""


class SteerMove(msgspec.Struct, frozen=True, tag="move", tag_field="type", forbid_unknown_fields=True):
    """Start the set-up figure, or resume the paused one."""

    command_id: str
    figure_index: NonNegativeInt


class SteerPause(msgspec.Struct, frozen=True, tag="pause", tag_field="type", forbid_unknown_fields=True):
    command_id: str
    figure_index: NonNegativeInt


class SteerCancel(msgspec.Struct, frozen=True, tag="cancel", tag_field="type", forbid_unknown_fields=True):
    command_id: str
    figure_index: NonNegativeInt


SteerCommand = SteerSetup | SteerMove | SteerPause | SteerCancel


class SteerOdometry(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The steerer's odometry after each sample of a running figure."""

    seq: NonNegativeInt
    command_id: str
    figure_index: NonNegativeInt
    time_base: NonNegativeInt
    """Time bases since the figure started (the MotionReport's creation time, seed 3.3.1)."""
    pose: Pose
    """Local pose, relative to the figure's start."""
    ticks: WheelPair
    """Signed travel ticks of each wheel since the figure started."""
    drift_error: float
    """e(k) of eq. 1.3.2."""


class SteeringFinished(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """SteeringFinishedEvent (seed 3.3.4): the target ticks are reached and the motors stopped."""

    seq: NonNegativeInt
    command_id: str
    figure_index: NonNegativeInt
    time_base: NonNegativeInt
    pose: Pose
    ticks: WheelPair
