"""The daemon: the chosen services of one robot on one bus session, started and stopped in order.

Usage (`lejon run`, `lejon demo` and the tests)::

    async with running_services("didi", "didi", mode="lockstep", seed=3,
                                bus=BusOptions.for_daemon(listen=("tcp/127.0.0.1:7500",))) as running:
        ...                       # clients connect to the endpoint, or use running.bus
        await running.failed()    # returns the exception when a service dies (e.g. LockstepTimeout)

Start order: rcx-sim, steerer, drive-model (each declares its subscriptions before its token).
Stop order (leaving the block, SIGINT/SIGTERM): drive-model ends the running figure with
`cancelled` and cancels the queue, the steerer drops the figure and stops the motors, rcx-sim
stops its clock and says `stopped`; then the session closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import logging
from collections.abc import AsyncIterator, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from lejon_bus.bridge import Bus
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import SERVICES, Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.profile import ControllerName, DriveParameters
from services.drive_model.core import QUEUE_LIMIT
from services.drive_model.journal import Journal
from services.drive_model.service import STALL_TIMEOUT_S, DriveModelService
from services.rcx_sim.service import LOCKSTEP_TIMEOUT_S, Mode, RcxSimService
from services.steerer.service import SteererService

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
) -> AsyncIterator[Running]:
    """Open a session, start the services, yield; on the way out stop them and close the session.
    `state_dir`: the drive-model's journal lives there (None: it keeps nothing across a restart)."""
    keys = Keys(robot)
    names = parse_services(services)
    drive = profile if isinstance(profile, DriveParameters) else load_profile(profile)
    session = await Bus.open(bus or BusOptions.for_daemon())
    running = Running(session, keys, drive, _failure=asyncio.get_running_loop().create_future())
    journals: list[Journal] = []
    try:
        for name in names:
            service: Service
            if name == "rcx-sim":
                rcx = RcxSimService(session, keys, drive, mode, seed, noise, lockstep_timeout_s)
                service = rcx
            elif name == "steerer":
                service = SteererService(session, keys, drive, controller)
            else:
                journal = Journal.for_robot(state_dir, robot) if state_dir is not None else None
                journals.extend([journal] if journal is not None else [])
                service = DriveModelService(
                    session, keys, drive, controller, id_prefix, stall_timeout_s, queue_limit, journal
                )
            service.start()
            running.services[name] = service
            if isinstance(service, RcxSimService) and service.task is not None:
                service.task.add_done_callback(lambda task: _on_clock_done(running, task))
        log.info("running %s for robot %s (%s, seed %d)", ", ".join(names), robot, mode, seed)
        yield running
    finally:
        try:
            await running.stop()
        finally:
            await session.close()
            for journal in journals:
                journal.close()
            if running._failure is not None and not running._failure.done():
                running._failure.cancel()


def _on_clock_done(running: Running, task: asyncio.Task[None]) -> None:
    if task.cancelled() or running._failure is None or running._failure.done():
        return
    error = task.exception()
    if error is not None:
        running._failure.set_result(error)
