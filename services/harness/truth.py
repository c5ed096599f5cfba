"""The simulator's ground truth over the bus (`rcx/truth`), recorded by sample, for the lab tools
that drive the daemon as a client (`lejon demo`, `lejon umbmark`).

The true end pose of a figure is the truth of the sample after the steerer's finished one (`seq +
1`): the motors stopped on that sample, so the robot has coasted for one time base, as the 2006
report's measurements take the pose where the robot came to rest (and as the in-process harness
does). `wait_for` waits on arriving samples, never on a clock tick.
"""

from __future__ import annotations

import asyncio
from collections.abc import Callable, Collection
from types import TracebackType

from lejon_bus.bridge import Subscription
from lejon_bus.client import LejonClient
from schemas.common import Pose
from schemas.drive import MotionEvent
from schemas.rcx import TruthPose


def rest_seq(end: MotionEvent) -> int | None:
    """The sample whose truth is where the robot came to rest after a figure's end event."""
    return None if end.seq is None else end.seq + 1


class TruthRecorder:
    """Every true pose from entering on, by sample (`poses`); `on_pose` sees each as it arrives."""

    def __init__(self, client: LejonClient, on_pose: Callable[[Pose], None] = lambda pose: None) -> None:
        self.poses: dict[int, Pose] = {}
        self._client = client
        self._on_pose = on_pose
        self._arrived = asyncio.Event()
        self._task: asyncio.Task[None] | None = None
        self._subscription: Subscription[TruthPose] | None = None

    async def __aenter__(self) -> TruthRecorder:
        self._subscription = subscription = self._client.truth()  # declared now: none is missed

        async def follow() -> None:
            async for sample in subscription:
                self.poses[sample.seq] = sample.pose
                self._on_pose(sample.pose)
                self._arrived.set()

        self._task = self._client.bus.spawn(follow(), "truth recorder")
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._task is not None:
            self._task.cancel()
        if self._subscription is not None:
            await self._subscription.close()

    def latest(self) -> Pose | None:
        """The truth of the latest sample recorded so far, None before the first."""
        return self.poses[max(self.poses)] if self.poses else None

    async def wait_for(self, seqs: Collection[int], timeout: float) -> bool:
        """Until the truth of every sample in `seqs` has arrived (True) or `timeout` s pass (False)."""
        try:
            async with asyncio.timeout(timeout):
                while not all(seq in self.poses for seq in seqs):
                    self._arrived.clear()
                    await self._arrived.wait()
        except TimeoutError:
            return False
        return True
