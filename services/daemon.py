"""The daemon: the chosen services of one robot on one bus session, started and stopped in order.

Usage (`lejon run`, `lejon demo` and the tests)::

    async with running_services("didi", "didi", mode="lockstep", seed=3,
                                bus=BusOptions.for_daemon(listen=("tcp/127.0.0.1:7500",))) as running:
        ...                       # clients connect to the endpoint, or use running.bus
        await running.failed()    # returns the exception when a service dies (e.g. LockstepTimeout)

A fleet (`lejon run --robots didi-1,didi-2`): several robots on one session, each with its own
key space, liveliness tokens, seed and services, so each behaves exactly as a lone robot::

    async with running_fleet(["didi-1", "didi-2"], "didi", mode="lockstep", seed=3) as fleet:
        fleet.robots[1]           # the Running of didi-2 (seed 4: robot i has seed + i)

Start order: numba's kernels compiled (`warm_up`), then rcx-sim, steerer, drive-model (each
declares its subscriptions before its token).
Stop order (leaving the block, SIGINT/SIGTERM): drive-model ends the running figure with
`cancelled` and cancels the queue, the steerer drops the figure and stops the motors, rcx-sim
stops its clock and says `stopped`; then the session closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
from collections.abc import AsyncIterator, Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from lejon_bus.bridge import Bus
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import SERVICES, Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.clients import Role
from schemas.profile import ControllerName, DriveParameters
from services.drive_model.access import Roles
from services.drive_model.core import QUEUE_LIMIT
from services.drive_model.journal import Journal
from services.drive_model.service import STALL_TIMEOUT_S, DriveModelService
from services.hardware.contract import WheelDevice
from services.hardware.service import BridgeService
from services.rcx_sim.service import LOCKSTEP_TIMEOUT_S, Mode, RcxSimService
from services.steerer.service import SteererService
from services.warm_up import warm_up

log = logging.getLogger("lejon.runner")

STOP_REASON = "daemon stopping"


class Service(Protocol):
    def start(self) -> None: ...
    async def shutdown(self, reason: str) -> None: ...


def parse_services(text: str | Iterable[str]) -> tuple[str, ...]:
    """`drive-model,steerer` → ("drive-model", "steerer"), in start order; unknown names refused."""
    names = [n.strip() for n in (text.split(",") if isinstance(text, str) else text) if n.strip()]
    unknown = [n for n in names if n not in SERVICES]
    if unknown or not names:
        raise InvalidInput("services", f"must be a comma-separated subset of {','.join(SERVICES)}")
    return tuple(n for n in reversed(SERVICES) if n in names)


@dataclass
class Running:
    bus: Bus
    keys: Keys
    profile: DriveParameters
    services: dict[str, Service] = field(default_factory=dict)
    _failure: asyncio.Future[BaseException] | None = None
    journal: Journal | None = None
    """The drive-model's journal, closed when the robot's session closes."""

    @property
    def drive_model(self) -> DriveModelService | None:
        service = self.services.get("drive-model")
        return service if isinstance(service, DriveModelService) else None

    @property
    def steerer(self) -> SteererService | None:
        service = self.services.get("steerer")
        return service if isinstance(service, SteererService) else None

    @property
    def rcx(self) -> RcxSimService | None:
        service = self.services.get("rcx-sim")
        return service if isinstance(service, RcxSimService) else None

    async def failed(self) -> BaseException:
        """Wait until a service dies by itself and return why (never returns while all is well)."""
        assert self._failure is not None
        return await asyncio.shield(self._failure)

    def close_failure(self) -> None:
        if self._failure is not None and not self._failure.done():
            self._failure.cancel()

    async def stop(self, reason: str = STOP_REASON) -> None:
        """Stop in order: drive-model, steerer, rcx-sim; an error in one does not keep the rest."""
        for name in ("drive-model", "steerer", "rcx-sim"):
            service = self.services.pop(name, None)
            if service is None:
                continue
            try:
                await service.shutdown(reason)
            except Exception:
                log.exception("%s did not shut down cleanly", name)


@dataclass(frozen=True)
class RobotOptions:
    """How the services of a robot run (everything but the robot id, the seed and the bus)."""

    profile: DriveParameters | str = "didi"
    services: str | Iterable[str] = SERVICES
    mode: Mode = "realtime"
    noise: bool = True
    controller: ControllerName | None = None
    lockstep_timeout_s: float = LOCKSTEP_TIMEOUT_S
    id_prefix: str = "cmd"
    stall_timeout_s: float = STALL_TIMEOUT_S
    queue_limit: int = QUEUE_LIMIT
    state_dir: Path | None = None
    """The drive-model's journal lives there (None: it keeps nothing across a restart)."""
    noise_stream: int = 0
    """The simulated robot's slip noise (RcxSimBatch `stream`): > 0 the same robots on new runs."""
    device: Callable[[DriveParameters, int], WheelDevice] | None = None
    """A real robot: the RCX's place goes to a bridge (`services/hardware`) to the device this
    makes of (profile, seed); None: the simulated RCX."""
    roles: Mapping[str, Role] = field(default_factory=dict)
    """Clients' roles in the drive-model's rules (the rest are operators): as in the router's ACL."""


async def start_robot(
    bus: Bus, robot: str, seed: int, options: RobotOptions, phase_s: float = 0.0
) -> Running:
    """Start the services of one robot on an open bus (stop them with `Running.stop`); `phase_s`
    delays a realtime clock's steps (see `RcxSimService`). If one fails to start, those already
    started are stopped again."""
    keys = Keys(robot)
    names = parse_services(options.services)
    profile = options.profile
    drive = profile if isinstance(profile, DriveParameters) else load_profile(profile)
    if "rcx-sim" in names or "steerer" in names:  # numba's kernels compiled before any token (warm_up)
        await asyncio.to_thread(warm_up, drive)
    running = Running(bus, keys, drive, _failure=bus.loop.create_future())
    if "drive-model" in names and options.state_dir is not None:  # checked before any service starts:
        running.journal = Journal.for_robot(options.state_dir, robot)  # a damaged one raises JournalError
    try:
        for name in names:
            service: Service
            if name == "rcx-sim" and options.device is not None:  # the RCX's slot, a bridge in it
                service = BridgeService(bus, keys, drive, options.device(drive, seed))
            elif name == "rcx-sim":
                service = RcxSimService(
                    bus,
                    keys,
                    drive,
                    options.mode,
                    seed,
                    options.noise,
                    options.lockstep_timeout_s,
                    phase_s,
                    stream=options.noise_stream,
                )
            elif name == "steerer":
                service = SteererService(bus, keys, drive, options.controller)
            else:
                service = DriveModelService(
                    bus,
                    keys,
                    drive,
                    options.controller,
                    options.id_prefix,
                    options.stall_timeout_s,
                    options.queue_limit,
                    running.journal,
                    Roles(options.roles),
                )
            service.start()
            running.services[name] = service
            if isinstance(service, RcxSimService | BridgeService) and service.task is not None:
                service.task.add_done_callback(lambda task: _on_clock_done(running, task))
    except BaseException:
        await running.stop()
        running.close_failure()
        raise
    log.info("running %s for robot %s (%s, seed %d)", ", ".join(names), robot, options.mode, seed)
    return running


@contextlib.asynccontextmanager
async def running_services(
    robot: str = "didi",
    profile: DriveParameters | str = "didi",
    services: str | Iterable[str] = SERVICES,
    mode: Mode = "realtime",
    seed: int = 0,
    bus: BusOptions | None = None,
    *,
    noise: bool = True,
    controller: ControllerName | None = None,
    lockstep_timeout_s: float = LOCKSTEP_TIMEOUT_S,
    id_prefix: str = "cmd",
    stall_timeout_s: float = STALL_TIMEOUT_S,
    queue_limit: int = QUEUE_LIMIT,
    state_dir: Path | None = None,
    roles: Mapping[str, Role] | None = None,
) -> AsyncIterator[Running]:
    """Open a session, start the services, yield; on the way out stop them and close the session."""
    options = RobotOptions(
        profile,
        services,
        mode,
        noise,
        controller,
        lockstep_timeout_s,
        id_prefix,
        stall_timeout_s,
        queue_limit=queue_limit,
        state_dir=state_dir,
        roles=dict(roles or {}),
    )
    async with running_fleet([robot], options, seed, bus) as fleet:
        yield fleet.robots[0]


@dataclass
class Fleet:
    """The robots of one process, on one session."""

    bus: Bus
    robots: list[Running]

    async def failed(self) -> tuple[str, BaseException]:
        """Wait until a service of any robot dies by itself: (robot, why)."""
        waits = {asyncio.ensure_future(r.failed()): r.keys.robot for r in self.robots}
        try:
            done, _ = await asyncio.wait(waits, return_when=asyncio.FIRST_COMPLETED)
            first = done.pop()
            return waits[first], first.result()
        finally:
            for wait in waits:
                wait.cancel()


def parse_robots(text: str) -> tuple[str, ...]:
    """`didi-1,didi-2` → ("didi-1", "didi-2"); empty, repeated or invalid ids refused."""
    robots = tuple(r.strip() for r in text.split(","))
    if not robots or any(not r for r in robots) or len(set(robots)) != len(robots):
        raise InvalidInput("robots", "must be a comma-separated list of distinct robot ids")
    for robot in robots:
        try:
            Keys(robot)
        except InvalidInput as error:
            raise InvalidInput("robots", f"{robot!r}: {error.rule}") from error
    return robots


@contextlib.asynccontextmanager
async def running_fleet(
    robots: Sequence[str], options: RobotOptions, seed: int = 0, bus: BusOptions | None = None
) -> AsyncIterator[Fleet]:
    """One session, the services of each robot on it (robot i with seed + i); on the way out every
    robot stops (concurrently) and the session closes.

    In realtime the robots' clocks are spread evenly over the time base: stepped all at once, the
    last robot's sample would wait behind every other robot's loop (p99 grows with N), as robots
    that were switched on together by hand never are."""
    parse_services(options.services)  # refuse bad input before joining the bus
    if not isinstance(options.profile, DriveParameters):
        options = dataclasses.replace(options, profile=load_profile(options.profile))
    session = await Bus.open(bus or BusOptions.for_daemon())
    fleet = Fleet(session, [])
    try:
        assert isinstance(options.profile, DriveParameters)
        spread_s = options.profile.time_base_ms / 1000.0 / max(1, len(robots))
        for i, robot in enumerate(robots):
            fleet.robots.append(await start_robot(session, robot, seed + i, options, i * spread_s))
        yield fleet
    finally:
        try:
            await asyncio.gather(*(r.stop() for r in fleet.robots))
        finally:
            await session.close()
            for running in fleet.robots:
                running.close_failure()
                if running.journal is not None:
                    running.journal.close()


def _on_clock_done(running: Running, task: asyncio.Task[None]) -> None:
    if task.cancelled() or running._failure is None or running._failure.done():
        return
    error = task.exception()
    if error is not None:
        running._failure.set_result(error)
