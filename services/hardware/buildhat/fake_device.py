"""`--device fake`: the Build HAT device class through the real library, against a fake HAT that
this process serves on a pty, with its simulated robot's true pose for `rcx/truth`."""

from __future__ import annotations

from typing import Literal

from schemas.common import Pose
from schemas.profile import DriveParameters, Ports
from services.hardware.buildhat.device import BuildHatDevice
from services.hardware.buildhat.fake_hat import FakeHat, Link
from services.hardware.contract import DeviceInfo


class FakeBuildHatDevice(BuildHatDevice):
    """A `BuildHatDevice` whose HAT is a `FakeHat` started on `open` and stopped on `close`."""

    def __init__(
        self,
        profile: DriveParameters,
        *,
        robot: DriveParameters | None = None,
        link: Link | None = None,
        seed: int = 0,
        noise: bool = True,
        initial_position: int = 0,
        mirrored: Literal["left", "right", "none"] = "left",
        pulse_s: float | None = None,
    ) -> None:
        """`robot`: the simulated robot behind the fake HAT, its motors on `robot.ports` (default
        `profile`: the robot the bridge is told about); `initial_position`: its counts at power-on."""
        super().__init__(profile, "", mirrored=mirrored, pulse_s=pulse_s)
        self.fake = FakeHat(
            robot or profile,
            link=link or Link(),
            seed=seed,
            noise=noise,
            mirrored=mirrored,
            initial_position=initial_position,
        )

    def open(self, ports: Ports) -> DeviceInfo:
        self.fake.start()
        self.device = self.fake.path
        try:
            return super().open(ports)
        except BaseException:
            self.fake.stop()
            raise

    def close(self) -> None:
        try:
            super().close()
        finally:
            self.fake.stop()

    def true_pose(self) -> tuple[float, Pose]:
        """The fake robot's time (ms since the HAT started) and exact pose."""
        truth = self.fake.truth()
        return truth.time_ms, truth.pose
