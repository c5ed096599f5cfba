"""drive-model ↔ steerer (report 3.3.4): steering parameters, setup/move/pause/cancel, finished."""

from __future__ import annotations

from typing import Literal

import msgspec

from schemas.common import NonNegativeInt, Pose, WheelPair
from schemas.profile import ControllerName

LegKind = Literal["translate", "rotate", "curve"]


class LegReference(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The ideal path of a leg, for a controller that steers on the pose (`lejon`).

    Given in the leg's commanded start frame: the commanded figure starts at the origin heading
    along x (report 1.3.3) and `start` is where the robot really is in that frame, so the figure
    is steered to its commanded end pose in the path's frame, not relative to where it began.
    """

    kind: LegKind
    size: float
    """TRANSLATE: distance in cm (negative: backwards); ROTATE: angle in degrees; CURVE: radius in cm."""
    angle_deg: float = 0.0
    """CURVE: the signed angle swept (positive: left)."""
    start: Pose = Pose()


class SteeringParameters(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """What the steerer needs to drive one figure (the report's tables 1.2)."""

    target_ticks: WheelPair
    """G_l, G_r >= 0: ticks each wheel must travel."""
    direction: WheelPair
    """D_l, D_r: +1 forward, −1 backward."""
    power: WheelPair
    """P_l, P_r: initial power levels."""
    drift_setpoint: float
    """v_d* = v_r − v_l in ticks per time base (direction-normalised ticks)."""
    reference: LegReference | None = None
    """The ideal path for the `lejon` controller; the drift controllers steer on ticks alone."""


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
    """Time bases since the figure started (the MotionReport's creation time, the 2006 report's 3.3.1)."""
    pose: Pose
    """Local pose, relative to the figure's start."""
    ticks: WheelPair
    """Signed travel ticks of each wheel since the figure started."""
    drift_error: float
    """e(k) of eq. 1.3.2."""
    counts: WheelPair | None = None
    """The raw cumulative counts of sample `seq` (left, right) as the RCX gave them: where the
    drive-model counts a coast from if the steerer is lost after this odometry (None: unknown,
    nothing is counted)."""
    epoch: NonNegativeInt = 0
    """The boot epoch of sample `seq` (SensorSample.epoch): counts of another epoch say nothing."""


class SteeringFinished(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """SteeringFinishedEvent (report 3.3.4): the target ticks are reached and the motors stopped."""

    seq: NonNegativeInt
    command_id: str
    figure_index: NonNegativeInt
    time_base: NonNegativeInt
    pose: Pose
    ticks: WheelPair
