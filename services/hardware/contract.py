"""The bridge contract: what any bridge between the bus and a real brick does, and the device seam.

A bridge takes the simulated RCX's place on the bus (`services/hardware/service.py` does the bus
side once for every device). To the steerer it must look exactly like the RCX:

1. It holds the liveliness token `alive/rcx` while the device is open and answering (never
   before the device said who it is and the profile's ports fit it).
2. It owns the clock: one `rcx/sensors` SensorSample per time base, read from the device on
   absolute deadlines: the raw counts (extended past the counter's wrap at the profile's
   `counter_max`, so they never jump), `seq` (one per time base: a tick whose read failed or came
   too late is a gap in `seq`, never a second sample), the boot `epoch`, `time_ms` (host monotonic
   time since the bridge started, when the counts were read), `read_at_ms` (host wall clock of
   the read) and `age_ms` (how old the counts were when published). A device stamps nothing
   itself: the time is the middle of the read's round trip.
3. It applies `rcx/motors` MotorCommands as they come: levels, brake (`stop`) or float, and the
   per-wheel `stop_after` ticks counted from the counts of sample `seq`, on the device where the
   device can count to a limit (NXT: a tacho limit), else on the next read.
4. The device stops by itself if the host dies: every driving command carries a limit of at most
   `GUARD_CM` of wheel travel past the counts of the sample it answers (`guard_ticks`), so a dead
   PC, bus or link leaves the robot at most that far (plus its coasting) from where the host last
   saw it. A device that cannot count a limit needs its own watchdog (the Build HAT's bridge on
   the Pi).
5. Its own deadman brakes both motors when no command came for `DEADMAN_TIME_BASES` time bases
   once commands had come, and says so once per outage in an RcxEvent `deadman`. A bridge waits
   5 (a real link's jitter; the guard of 4. bounds the travel meanwhile); the simulated RCX, whose
   commands never cross a real link, brakes on the first (services.rcx_sim.service).
6. A restart is a new epoch (a random one per start); `rcx/event` says `started` and `stopped`.
7. A profile that does not fit the device is refused before anything moves: `InvalidInput` naming
   the profile field (`ports.motor_left`, ...) and the rule, an RcxEvent `stopped` with the reason,
   no token. Reversed motors and backward-counting sensors are the steerer's business (the
   profile's `motors_reversed`, `sensors_count_backward`): a bridge passes levels and counts as
   the device has them, never turning a sign itself.

The device seam is `WheelDevice`: a new brick (EV3, a Pybricks hub) is one module implementing
it; the suite `tests/hardware/test_conformance.py` checks every point above over zenoh.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

from lejon_bus.kinematics import Constants
from schemas.common import Pose, WheelPair
from schemas.profile import DriveParameters, Ports
from schemas.rcx import MotorOutput

RCX_NAME = "rcx"
"""The token a bridge holds: `alive/rcx` (the drive-model takes `rcx` or `rcx-sim` as the RCX)."""
DEADMAN_TIME_BASES = 5
"""A bridge's deadman: time bases without a motor command before it brakes (rule 5)."""
GUARD_CM = 5.0
"""Wheel travel past the last sample's counts after which the device stops a motor by itself
(the ≤ 10 cm stop rule: this, plus the coasting from full speed)."""
KEEPALIVE_S = 30.0
"""How often a bridge tells a brick that sleeps when left alone that someone is there."""
LINK_TIMEOUT_S = 2.0
"""No successful read for this long: the link is gone, the bridge stops (exit 1)."""


class DeviceError(RuntimeError):
    """The device or its link failed (not found, gone, no answer): what happened and what to do."""


@dataclass(frozen=True)
class DeviceInfo:
    """What a device says about itself when opened (`lejon hardware check` prints it)."""

    kind: str
    """The family: "NXT", "Build HAT", ..."""
    name: str
    firmware: str
    battery_mv: int | None
    motor_ports: tuple[str, ...]
    """The ports the profile's `[ports]` may name."""
    counter_max: int
    """Largest count the device's counters hold before they wrap (NXT: 2**31 − 1)."""
    transport: str
    """How it is reached: "usb", "bluetooth 00:16:53:…", "socket 127.0.0.1:2727", ..."""


@dataclass(frozen=True)
class Reading:
    """Both wheels' raw counts from one read of the device."""

    left: int
    right: int
    read_at: float
    """Host monotonic time (s, `time.monotonic`) the counts were read: the round trip's middle."""
    wall_ms: float
    """The same instant on the host's wall clock (Unix ms)."""
    marks: tuple[int, ...] = ()
    """Device-private state at the read that a later `apply` counts from (NXT: the tacho counts)."""


@runtime_checkable
class WheelDevice(Protocol):
    """Two motors with encoders behind a link; blocking calls, made one at a time from one thread.

    A device whose motors coast on past a limit (the NXT: its power runs down over 100 ms) says
    `limit_brakes = False`: its limits are then only the guard, and the bridge brakes each wheel
    on its `stop_after` tick itself (reading as often as the link allows near the stop)."""

    limit_brakes: bool

    def open(self, ports: Ports) -> DeviceInfo:
        """Connect and identify; refuse (`InvalidInput` on `ports.*`) a profile that does not fit."""
        ...

    def read(self) -> Reading:
        """Both counts, in as few round trips as the device allows."""
        ...

    def apply(self, left: MotorOutput, right: MotorOutput, limit: WheelPair, since: Reading) -> None:
        """Set both outputs; a driven wheel stops by itself once it has counted `limit` ticks past
        its count in `since` (brakes where the device can, else floats)."""
        ...

    def keep_alive(self) -> None:
        """Keep a brick that sleeps when idle awake (no-op for those that do not)."""
        ...

    def close(self) -> None:
        """Float the motors where possible and let go of the link (idempotent)."""
        ...


@runtime_checkable
class TrueRobot(Protocol):
    """A fake device's simulated robot: its exact pose, for `rcx/truth` (tests and measurements)."""

    def true_pose(self) -> tuple[float, Pose]:
        """(robot time ms, the axle midpoint's pose, heading unwrapped)."""
        ...


def guard_ticks(profile: DriveParameters, guard_cm: float = GUARD_CM) -> int:
    """`guard_cm` of the lesser wheel's travel in ticks (TPC of eq. 1.2.5), at least 1."""
    return max(1, int(guard_cm * Constants.of(profile).tpc))


def unwrap(previous: int, raw: int, counter_max: int) -> int:
    """The continuous count after `previous` given the device's `raw` count, which wraps from
    `counter_max` to −(counter_max + 1) (two's complement): the step is the shortest one."""
    span = 2 * (counter_max + 1)
    step = (raw - previous) % span
    if step > counter_max:
        step -= span
    return previous + step
