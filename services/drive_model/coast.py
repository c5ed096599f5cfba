"""The ticks a robot drives after its steerer is lost: counted from the RCX's cumulative counts.

When the steerer vanishes mid-figure, its last odometry is the last pose anyone computed; the
robot drives on until the brake takes effect and then coasts. Each odometry carries the raw
cumulative counts and the boot epoch of the sample it was computed from, and the RCX's samples
carry the counts still: once they stand still, the ticks since the last odometry's sample become
a pose increment (the steerer's own odometry, the 2006 report's 1.3.2), which the global pose takes.

Only an accounting needs samples, so the service follows `rcx/sensors` only while `accounting`
(from `lost` until the increment, a give-up, a restarted RCX or a new figure): a figure that runs
normally costs the drive-model no sample at all. Pure: odometry and samples in, a pose out.
"""

from __future__ import annotations

import math

from lejon_bus.kinematics import Constants
from lejon_bus.odometry import PoseArrays, odometry_step
from schemas.common import Pose, WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import SensorSample
from schemas.steer import SteerOdometry

STILL_SAMPLES = 3
"""The robot stands when its counts did not change for this many samples."""
GIVE_UP_SAMPLES = 100
"""...or the accounting gives up (the pose stays uncertain) after this many."""


class Coast:
    def __init__(self, profile: DriveParameters) -> None:
        self.constants = Constants.of(profile)
        self._sign = -1 if profile.sensors_count_backward else 1
        self._last: SteerOdometry | None = None
        self._from: SteerOdometry | None = None
        """The lost figure's last odometry (its sample's counts and epoch), while accounting."""
        self._previous: WheelPair | None = None
        """The counts of the sample before, to tell a standing robot."""
        self._seen = self._still = 0

    @property
    def accounting(self) -> bool:
        """Counting a coast: the samples are wanted."""
        return self._from is not None

    def odometry(self, msg: SteerOdometry) -> None:
        """The running figure's latest odometry."""
        self._last = msg

    def lost(self) -> bool:
        """The steerer is gone mid-figure: count from its last odometry's sample, if its counts are
        known (an odometry without them, from an older steerer, leaves the pose uncertain)."""
        start = self._last if self._last is not None and self._last.counts is not None else None
        self._from, self._previous = start, start.counts if start is not None else None
        self._seen = self._still = 0
        return start is not None

    def cancel(self) -> None:
        """A new figure starts: the pose moves on, too late to account."""
        self._from, self._last = None, None

    def sample(self, sample: SensorSample) -> Pose | None:
        """While accounting: once the robot stands, the increment since the last odometry (once)."""
        start = self._from
        if start is None or start.counts is None:
            return None
        if sample.epoch != start.epoch:  # the RCX restarted: its counts start again, nobody knows
            self._from = None
            return None
        if sample.seq <= start.seq:  # the odometry's own sample again (a republication), or older
            return None
        counts = WheelPair(sample.ticks_left, sample.ticks_right)
        self._still = 0 if counts != self._previous else self._still + 1
        self._previous = counts
        self._seen += 1
        if self._seen > GIVE_UP_SAMPLES:
            self._from = None
            return None
        if self._still < STILL_SAMPLES:
            return None
        self._from = None
        d_left = self._sign * (sample.ticks_left - start.counts.left)
        d_right = self._sign * (sample.ticks_right - start.counts.right)
        pose = odometry_step(PoseArrays.zeros(), float(d_left), float(d_right), self.constants)
        return Pose(float(pose.x), float(pose.y), math.degrees(float(pose.theta)))
