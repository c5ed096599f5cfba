"""The ticks a robot drives after its steerer is lost: counted from the RCX's cumulative counts.

When the steerer vanishes mid-figure, its last odometry is the last pose anyone computed; the
robot drives on until the brake takes effect and then coasts. The RCX's samples still carry the
cumulative counts, so the drive-model keeps the recent ones: once the counts stand still, the
ticks since the sample of the last odometry become a pose increment (the steerer's own odometry,
seed 1.3.2), which the global pose takes. Pure: samples and odometry in, a pose out.
"""

from __future__ import annotations

import math
from collections import OrderedDict

from lejon_bus.kinematics import Constants
from lejon_bus.odometry import PoseArrays, odometry_step
from schemas.common import Pose
from schemas.profile import DriveParameters
from schemas.rcx import SensorSample
from schemas.steer import SteerOdometry

KEPT_SAMPLES = 64
"""Recent samples kept (the last odometry is at most a few samples old when the steerer goes)."""
STILL_SAMPLES = 3
"""The robot stands when its counts did not change for this many samples."""
GIVE_UP_SAMPLES = 100
"""...or the accounting gives up (the pose stays uncertain) after this many."""


class Coast:
    def __init__(self, profile: DriveParameters) -> None:
        self.constants = Constants.of(profile)
        self._sign = -1 if profile.sensors_count_backward else 1
        self._counts: OrderedDict[int, SensorSample] = OrderedDict()
        self._last: SteerOdometry | None = None
        self._from: SensorSample | None = None
        """The sample of the lost figure's last odometry, while accounting."""
        self._seen = self._still = 0

    @property
    def accounting(self) -> bool:
        return self._from is not None

    def odometry(self, msg: SteerOdometry) -> None:
        """The running figure's latest odometry."""
        self._last = msg

    def lost(self) -> bool:
        """The steerer is gone mid-figure: count from its last odometry's sample, if still known."""
        start = self._counts.get(self._last.seq) if self._last is not None else None
        self._from, self._seen, self._still = start, 0, 0
        return start is not None

    def cancel(self) -> None:
        """A new figure starts: the pose moves on, too late to account."""
        self._from, self._last = None, None

    def sample(self, sample: SensorSample) -> Pose | None:
        """Keep the sample; once the robot stands, the increment since the last odometry (once)."""
        previous = next(reversed(self._counts.values()), None)
        self._counts[sample.seq] = sample
        while len(self._counts) > KEPT_SAMPLES:
            self._counts.popitem(last=False)
        start = self._from
        if start is None:
            return None
        if sample.epoch != start.epoch:  # the RCX restarted: its counts start again, nobody knows
            self._from = None
            return None
        moved = previous is None or (previous.ticks_left, previous.ticks_right) != (
            sample.ticks_left,
            sample.ticks_right,
        )
        self._still = 0 if moved else self._still + 1
        self._seen += 1
        if self._seen > GIVE_UP_SAMPLES:
            self._from = None
            return None
        if self._still < STILL_SAMPLES:
            return None
        self._from = None
        d_left = self._sign * (sample.ticks_left - start.ticks_left)
        d_right = self._sign * (sample.ticks_right - start.ticks_right)
        pose = odometry_step(PoseArrays.zeros(), float(d_left), float(d_right), self.constants)
        return Pose(float(pose.x), float(pose.y), math.degrees(float(pose.theta)))
