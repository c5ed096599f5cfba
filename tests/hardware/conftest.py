"""The bridges under the conformance suite: a registry, one entry per bridge.

Each `BridgeKind` says how to start its bridge on a daemon session (with the fake device it talks
to, through the device's real library) and what it can be asked (ports to refuse, a counter to
wrap, a link to cut). `BRIDGES` is the list the suite is parametrised over: a new bridge (the
Build HAT's, EV3's) is one more entry here.

Every bridge runs on a real zenoh session on a free loopback port; the test watches and drives it
from a client session, as the steerer would (`rcx/sensors` in, `rcx/motors` out).
"""

from __future__ import annotations

import asyncio
import contextlib
import socket
from collections.abc import AsyncIterator, Callable
from dataclasses import dataclass, field
from typing import Any

import msgspec
import pytest

from lejon_bus.bridge import Bus, Subscription
from lejon_bus.keys import Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.common import WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, MotorOutput, RcxEvent, SensorSample, TruthPose
from services.drive_model.service import DriveModelService
from services.hardware.buildhat.fake_device import FakeBuildHatDevice
from services.hardware.contract import DEADMAN_TIME_BASES
from services.hardware.nxt.bridge import FakeNxt
from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick
from services.hardware.nxt.firmware import Wiring
from services.hardware.service import BridgeService
from services.rcx_sim.service import DEADMAN_TIME_BASES as RCX_SIM_DEADMAN
from services.rcx_sim.service import RcxSimService
from services.steerer.service import SteererService

ROBOT = "conf"


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@dataclass(frozen=True)
class Started:
    """What a kind's `start` made: the service on the bus and the fake device behind it."""

    service: BridgeService | RcxSimService
    cut: Callable[[], None] | None = None
    """Takes the link to the device away (None: there is none)."""
    close: Callable[[], None] = lambda: None


@dataclass(frozen=True)
class BridgeKind:
    id: str
    profile: str
    """The profile the suite drives it with."""
    start: Callable[[Bus, Keys, DriveParameters, DriveParameters, dict[str, Any]], Started]
    """(daemon bus, keys, the bridge's profile, the robot behind the device, options) → Started;
    options: seed, rotation_start (counts start there), pulse_s (a Build HAT's own stop), ... (a
    kind ignores what it cannot do)."""
    token: str = "rcx"
    """The liveliness token it holds (the simulated RCX keeps its own name, `rcx-sim`)."""
    refuses_ports: bool = True
    """It checks the profile's [ports] against the device."""
    wraps: bool = True
    """Its device's counter can be started near `counter_max` (the simulator's never wraps)."""
    stop_after_ticks: int = 6
    """A wheel told to stop after N ticks stops within N ± this many (its coasting included)."""
    deadman_time_bases: int = DEADMAN_TIME_BASES
    """Time bases without a command before its deadman brakes (options: `deadman_time_bases`)."""


def _deadman(options: dict[str, Any]) -> int:
    return int(options.get("deadman_time_bases", DEADMAN_TIME_BASES))


def _rcx_sim(
    bus: Bus, keys: Keys, profile: DriveParameters, robot: DriveParameters, options: dict[str, Any]
) -> Started:
    assert robot == profile, "the simulated RCX is its own robot"
    deadman = options.get("deadman_time_bases", RCX_SIM_DEADMAN)
    return Started(
        RcxSimService(bus, keys, profile, "realtime", seed=options.get("seed", 0), deadman_time_bases=deadman)
    )


def _nxt(link: str) -> Callable[[Bus, Keys, DriveParameters, DriveParameters, dict[str, Any]], Started]:
    def start(
        bus: Bus, keys: Keys, profile: DriveParameters, robot: DriveParameters, options: dict[str, Any]
    ) -> Started:
        brick = FakeBrick(
            robot,
            options.get("latency", LATENCIES["usb"]),
            wiring=Wiring(robot.ports.motor_left, robot.ports.motor_right),
            seed=options.get("seed", 0),
            rotation_start=options.get("rotation_start", 0),
        )
        device = FakeNxt.serve(brick, link)
        service = BridgeService(bus, keys, profile, device, deadman_time_bases=_deadman(options))
        return Started(service, brick.cut, brick.close)

    return start


def _buildhat(
    bus: Bus, keys: Keys, profile: DriveParameters, robot: DriveParameters, options: dict[str, Any]
) -> Started:
    """The Build HAT's device through the buildhat library, its fake HAT on a pty in this process."""
    device = FakeBuildHatDevice(
        profile,
        robot=robot,
        seed=options.get("seed", 0),
        initial_position=options.get("rotation_start", 0),
        pulse_s=options.get("pulse_s"),
    )
    service = BridgeService(bus, keys, profile, device, deadman_time_bases=_deadman(options))
    return Started(service, device.fake.go_silent, device.fake.stop)


BRIDGES: list[BridgeKind] = [
    BridgeKind(
        "rcx-sim",
        "didi",
        _rcx_sim,
        token="rcx-sim",
        refuses_ports=False,
        wraps=False,
        stop_after_ticks=3,
        deadman_time_bases=RCX_SIM_DEADMAN,
    ),
    # the NXT at full power from rest over USB's latency: its brake coast (6-9 ticks), the link's jitter
    BridgeKind("nxt-socket", "nxt", _nxt("socket"), stop_after_ticks=30),
    BridgeKind("nxt-devfile", "nxt", _nxt("devfile"), stop_after_ticks=30),
    # the HAT at full power (~18 ticks a time base): the brake timed between its 10 ms position
    # lines from the wheel's speed, then its coasting (~12 ticks)
    BridgeKind("buildhat", "spike", _buildhat, stop_after_ticks=20),
]
"""Every bridge the suite checks; add one entry for a new bridge."""


@dataclass
class BridgeRig:
    """One bridge on a daemon session, watched and driven from a client session."""

    kind: BridgeKind
    keys: Keys
    profile: DriveParameters
    daemon: Bus
    client: Bus
    started: Started
    samples: Subscription[SensorSample]
    events: Subscription[RcxEvent]
    truth: Subscription[TruthPose]
    seen: list[RcxEvent] = field(default_factory=list)
    above: list[SteererService | DriveModelService] = field(default_factory=list)
    """The steerer and the drive-model when the rig is `full`."""

    @property
    def service(self) -> BridgeService | RcxSimService:
        return self.started.service

    async def sample(self, timeout: float = 3.0) -> SensorSample:
        return await self.samples.get(timeout)

    async def fresh(self, timeout: float = 3.0) -> SensorSample:
        """The next sample published from now on (older ones waiting are dropped)."""
        while self.samples.get_nowait() is not None:
            pass
        return await self.sample(timeout)

    def command(
        self, seq: int, left: MotorOutput, right: MotorOutput, stop_after: WheelPair | None = None
    ) -> None:
        self.client.publish(self.keys.motors, MotorCommand(seq, (left, right), stop_after=stop_after))

    async def event(self, kind: str, timeout: float = 5.0) -> RcxEvent:
        async with asyncio.timeout(timeout):
            while True:
                event = await self.events.get(timeout)
                self.seen.append(event)
                if event.kind == kind:
                    return event

    async def alive(self) -> set[str]:
        return set(await self.client.alive(self.keys.alive_all, timeout=2.0))


@contextlib.asynccontextmanager
async def open_bridge(
    kind: BridgeKind,
    profile: DriveParameters | None = None,
    robot: DriveParameters | None = None,
    *,
    ready: bool = True,
    full: bool = False,
    **options: Any,
) -> AsyncIterator[BridgeRig]:
    """Start `kind` (with `profile`, default the kind's; the device's robot `robot`, default the
    profile) and a client; `ready`: wait for its first sample; `full`: the steerer and the
    drive-model too, on the same daemon session (submit through `rig.client`)."""
    profile = profile or load_profile(kind.profile)
    robot = robot or profile
    endpoint = free_endpoint()
    keys = Keys(ROBOT)
    daemon = await Bus.open(BusOptions.for_daemon(listen=(endpoint,)))
    client = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    started: Started | None = None
    rig: BridgeRig | None = None
    try:
        samples = client.subscribe(keys.sensors, SensorSample)
        events = client.subscribe(keys.rcx_event, RcxEvent)
        truth = client.subscribe(keys.truth, TruthPose)
        await asyncio.sleep(0.1)  # the client's subscriptions reach the daemon
        started = kind.start(daemon, keys, profile, robot, options)
        started.service.start()
        rig = BridgeRig(kind, keys, profile, daemon, client, started, samples, events, truth)
        if ready:
            await rig.sample(timeout=10.0)
        if full:
            rig.above = [SteererService(daemon, keys, profile), DriveModelService(daemon, keys, profile)]
            for service in rig.above:
                service.start()
        yield rig
    finally:
        if started is not None and rig is not None:
            for above in reversed(rig.above):
                with contextlib.suppress(Exception):
                    await above.shutdown("test over")
        if started is not None:
            with contextlib.suppress(Exception):
                await started.service.shutdown("test over")
            started.close()
        await client.close()
        await daemon.close()


@pytest.fixture(params=BRIDGES, ids=[k.id for k in BRIDGES])
def kind(request: pytest.FixtureRequest) -> BridgeKind:
    """Each bridge of the registry in turn."""
    kind: BridgeKind = request.param
    return kind


ONE_LINK_PER_DEVICE = [k for k in BRIDGES if k.id in ("nxt-socket", "buildhat")]
"""A real device's bridge each, the NXT on one of its links (for what takes long in real time)."""


@pytest.fixture(params=ONE_LINK_PER_DEVICE, ids=[k.id for k in ONE_LINK_PER_DEVICE])
def device_kind(request: pytest.FixtureRequest) -> BridgeKind:
    """Each real device's bridge in turn, one link each."""
    kind: BridgeKind = request.param
    return kind


@pytest.fixture
def bridge() -> Any:
    """`open_bridge(kind, profile=None, robot=None, *, ready=True, **options)`."""
    return open_bridge


@pytest.fixture
def reversed_robot() -> Any:
    return reversed_profile


def reversed_profile(profile: DriveParameters) -> DriveParameters:
    """The same robot with its motors mounted the other way round (and its sensors with them)."""
    return msgspec.structs.replace(profile, motors_reversed=True, sensors_count_backward=True)
