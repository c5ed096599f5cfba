"""Stall detection over the bus: a figure whose wheels do not move while driven fails.

The steerer's odometry carries the ticks each wheel travelled since the figure started; when
neither changes for `STALL_S` of the figure's time bases (a blocked robot, a motor that gives no
torque) the drive-model fails the figure (`stalled`), with the pose it reached, and brakes the
motors — what `services.harness.SimulationStuck` does in process. Pure: it counts time bases.
"""

from __future__ import annotations

import math

from schemas.profile import DriveParameters
from schemas.steer import SteerOdometry

STALL_S = 1.0
"""Wheels still for this long while a figure is driven: stalled (DIDI: 10 time bases)."""


class StallWatch:
    def __init__(self, profile: DriveParameters, stall_s: float = STALL_S) -> None:
        self.limit = max(1, math.ceil(stall_s * 1000.0 / profile.time_base_ms))
        self._figure: tuple[str, int] | None = None
        self._ticks = (0, 0)
        self._since = 0

    def stalled(self, msg: SteerOdometry, driven: bool = True) -> bool:
        """True once, on the odometry at which the running figure's wheels have been still too long
        while `driven` (MOVING): a pause stands the wheels on purpose, so it starts the count anew."""
        figure, ticks = (msg.command_id, msg.figure_index), (msg.ticks.left, msg.ticks.right)
        if figure != self._figure or ticks != self._ticks or not driven:
            self._figure, self._ticks, self._since = figure, ticks, msg.time_base
            return False
        if msg.time_base - self._since < self.limit:
            return False
        self._since = msg.time_base  # said once; a figure that goes on being still says it again later
        return True

    def reason(self) -> str:
        return f"stalled: the wheels did not move for {self.limit} time bases while driven"
