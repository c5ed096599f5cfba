"""The NXT bridge's parts put together: a transport string → a `WheelDevice` (a real brick, or a
fake brick served in this process), and each transport's time base."""

from __future__ import annotations

import msgspec

from schemas.common import Pose
from schemas.profile import DriveParameters
from services.hardware.contract import WheelDevice
from services.hardware.nxt.device import NxtDevice, Transport
from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick, Latency
from services.hardware.nxt.firmware import Wiring

FAKE = "fake"


class FakeNxt(NxtDevice):
    """An NXT device on a fake brick it owns (served on a loopback socket): the whole bridge,
    nxt-python included, and the fake's simulated robot as the truth."""

    def __init__(self, brick: FakeBrick, transport: Transport) -> None:
        super().__init__(transport)
        self.fake = brick

    @classmethod
    def serve(cls, brick: FakeBrick, link: str = "socket") -> FakeNxt:
        if link == "devfile":
            return cls(brick, Transport("devfile", brick.serve_pty()))
        host, port = brick.serve_socket()
        return cls(brick, Transport("socket", host, port))

    def true_pose(self) -> tuple[float, Pose]:
        return self.fake.true_pose()

    def close(self) -> None:
        try:
            super().close()
        finally:
            self.fake.close()


def nxt_device(
    transport: str, robot: DriveParameters, seed: int = 0, latency: Latency | None = None
) -> WheelDevice:
    """`usb`, `bluetooth:ADDR`, `socket:HOST:PORT`, `devfile:PATH`, or `fake` (a fake brick with
    USB's latency in this process, `robot` behind it, wired to the profile's ports)."""
    if transport == FAKE:
        ports = robot.ports
        brick = FakeBrick(
            robot, latency or LATENCIES["usb"], wiring=Wiring(ports.motor_left, ports.motor_right), seed=seed
        )
        return FakeNxt.serve(brick)
    return NxtDevice(Transport.parse(transport))


TIME_BASE_MS = {"usb": 50, "socket": 50, "devfile": 50, "bluetooth": 200, FAKE: 50}
"""The default time base of each transport (docs/guide/hardware.md has the measurements)."""


def time_base_for(transport: str) -> int:
    return TIME_BASE_MS[transport.partition(":")[0]]


def with_time_base(profile: DriveParameters, time_base_ms: int) -> DriveParameters:
    """The profile on another time base: its per-time-base quantities (the velocity vector, the
    most ticks in one) scaled; everything per second or per tick stays."""
    if time_base_ms == profile.time_base_ms:
        return profile
    scale = time_base_ms / profile.time_base_ms
    return msgspec.structs.replace(
        profile,
        time_base_ms=time_base_ms,
        velocity_vector=[round(v * scale, 4) for v in profile.velocity_vector],
        max_ticks_per_time_base=max(1, round(profile.max_ticks_per_time_base * scale)),
    )
