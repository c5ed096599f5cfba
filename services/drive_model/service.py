"""The drive-model service: the drive-model core on the bus.

Queryables `drive/submit` (SubmitPath → Accepted | Rejected), `drive/control` (ControlRequest →
Done | Rejected), `drive/state` ([StateRequest] → DriveState) and `drive/status` (StatusRequest →
PathStatus | Rejected); it follows the steerer on `steer/odometry` and
`steer/finished`, the services' liveliness tokens on `alive/*`, the RCX's deadman on `rcx/event`
and, only while it accounts the
coast of a lost steerer (`coast.py`), the RCX's samples on `rcx/sensors`; it publishes every effect of
the core in order: MotionEvents on `drive/event/<kind>`, MotionReports on `drive/report`,
SteerCommands on `steer/command`. A request that does not decode is refused with the field and
the rule and never reaches the core. Everything runs on the loop, so the core needs no lock.
"""

from __future__ import annotations

import asyncio
import collections
import logging
import time
from collections.abc import Sequence

from lejon_bus.bridge import Bus, PresenceChange, Raw, Subscription
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Keys
from schemas.clients import LeaseEvent, LeaseRequest
from schemas.drive import (
    ControlReply,
    ControlRequest,
    DriveState,
    LeaseReply,
    MotionEvent,
    MotionReport,
    Rejected,
    StateRequest,
    StatusRequest,
    SubmitPath,
    SubmitReply,
)
from schemas.estop import EStopResume
from schemas.profile import ControllerName, DriveParameters
from schemas.rcx import MotorCommand, RcxEvent, SensorSample
from schemas.steer import SteeringFinished, SteerOdometry, SteerSetup
from services.drive_model.access import Access, AccessEffect, Roles
from services.drive_model.coast import Coast
from services.drive_model.core import QUEUE_LIMIT, DriveModelCore
from services.drive_model.history import PathRecord
from services.drive_model.journal import Journal, JournalError
from services.drive_model.stall import StallWatch
from services.estop.guard import checked

log = logging.getLogger("lejon.drive-model")

NAME = "drive-model"
CLIENTS_PERIOD_S = 0.05
"""How often leases and e-stop endpoints are looked at (a lapse is noticed this late at most)."""
STALL_TIMEOUT_S = 2.0
"""A moving figure without odometry for this long fails (20 of DIDI's time bases)."""
DEADMAN_GRACE_TIME_BASES = 3
"""After the RCX's deadman braked, the time bases the steerer has to answer again before its
figure fails: a steerer late by a time base or two drives on, a stopped one fails within 0.3 s
(DIDI) of the brake."""
FLUSH_BATCH = 256
"""Effects published per loop turn after a control reply (a cancel of 10,000 figures: 40 turns)."""
RCX_SERVICES = frozenset({"rcx-sim", "rcx"})
"""Either the simulator or, later, a hardware bridge under `alive/rcx`."""


def _rejected(error: InvalidInput) -> Rejected:
    return Rejected(error.field, error.rule)


class DriveModelService:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        profile: DriveParameters,
        controller: ControllerName | None = None,
        id_prefix: str = "cmd",
        stall_timeout_s: float = STALL_TIMEOUT_S,
        queue_limit: int = QUEUE_LIMIT,
        journal: Journal | None = None,
        roles: Roles | None = None,
    ) -> None:
        self.bus = bus
        self.keys = keys
        self.core = DriveModelCore(profile, controller, id_prefix, queue_limit)
        self.access = Access(self.core, roles)
        """Identities, roles, the lease and the e-stop in front of the core (access.py)."""
        self._clients_task: asyncio.Task[None] | None = None
        self.journal = journal
        """None: nothing outlives the process (tests, `lejon demo`)."""
        self._stall = StallWatch(profile)
        self._time_base_s = profile.time_base_ms / 1000.0
        self._coast = Coast(profile)
        self._samples: Subscription[SensorSample] | None = None
        """`rcx/sensors`, declared only while the coast is accounted (`_follow_samples`)."""
        self.alive: set[str] = set()
        self.stall_timeout_s = stall_timeout_s
        self._heard = 0.0
        """Loop time of the last odometry (or of the last moment nothing was moving)."""
        self._watchdog_task: asyncio.Task[None] | None = None
        self._outbox: collections.deque[AccessEffect] = collections.deque()
        """Effects of a control request, published after its reply (`publish_after_reply`)."""
        self._flush_scheduled = False
        self._defects_logged = 0

    @property
    def following_samples(self) -> bool:
        """Subscribed to `rcx/sensors` (only while a lost steerer's coast is accounted)."""
        return self._samples is not None

    def start(self) -> None:
        """Declare the queryables, the subscriptions and the watcher, then the token."""
        bus, keys = self.bus, self.keys
        bus.serve(keys.submit, SubmitPath, self._submit, _rejected)
        bus.serve(keys.control, ControlRequest, self._control, _rejected)
        bus.serve_keyed(keys.key("drive/submit/*"), SubmitPath, self._submit_as, _rejected)
        bus.serve_keyed(keys.key("drive/control/*"), ControlRequest, self._control_as, _rejected)
        bus.serve_keyed(keys.key("lease/request/*"), LeaseRequest, self._lease_as, _rejected)
        bus.handle(bus.subscribe_raw(keys.estop_endpoints), self._check_in, "drive-model estop")
        bus.serve(keys.state, StateRequest, self._state, _rejected, empty=StateRequest)
        bus.serve(keys.status, StatusRequest, self.core.status, _rejected)
        bus.handle(bus.subscribe(keys.steer_odometry, SteerOdometry), self._odometry, "drive-model odometry")
        bus.handle(
            bus.subscribe(keys.steer_finished, SteeringFinished), self._finished, "drive-model finished"
        )
        bus.handle(bus.watch_alive(keys.alive_all), self._presence, "drive-model presence")
        bus.handle(bus.subscribe(keys.rcx_event, RcxEvent), self._rcx_event, "drive-model rcx events")
        if self.journal is not None:
            recovered = self.journal.load()
            effects = self.core.restore(recovered.issued, recovered.pose, recovered.paths)
            log.info(
                "journal %s: %d paths, next id after %d; %d figures had not ended: failed",
                self.journal.path,
                len(recovered.paths),
                recovered.issued,
                len(effects),
            )
            self.publish(effects)
        bus.declare_token(keys.alive(NAME))
        self._heard = bus.loop.time()
        self._watchdog_task = bus.spawn(self._watchdog(), "drive-model watchdog")
        self._clients_task = bus.spawn(self._clients(), "drive-model leases and e-stop")
        log.info("drive-model up for robot %s", keys.robot)

    def publish(self, effects: Sequence[AccessEffect]) -> None:
        """Publish at once, after whatever a control request left in the outbox: the bus sees the
        effects in the order the core made them. Journaled first: what is published is on disk."""
        self._defects()
        self._journal(effects)
        while self._outbox:
            self._flush(len(self._outbox))
        self._send(effects)

    def publish_after_reply(self, effects: Sequence[AccessEffect]) -> None:
        """Publish from the next loop turns, `FLUSH_BATCH` at a time: the reply goes first, so that
        a `cancel --all` or a `clear` of a full queue answers at once, and the loop stays free."""
        self._defects()
        self._journal(effects, always=True)  # a reset-pose has no effect but changes the pose
        self._outbox.extend(effects)
        if self._outbox and not self._flush_scheduled:
            self._flush_scheduled = True
            self.bus.loop.call_soon(self._flush, FLUSH_BATCH)

    def _defects(self) -> None:
        """Log each exception the core caught in a handler (it failed the figure cleanly)."""
        if self.core.internal_errors != self._defects_logged:
            self._defects_logged = self.core.internal_errors
            error = self.core.last_error
            log.error("a drive-model handler raised; its figure failed", exc_info=error)

    def _journal(self, effects: Sequence[AccessEffect], always: bool = False) -> None:
        if self.journal is None:
            return
        events = [e for e in effects if isinstance(e, MotionEvent)]
        if not events and not always:
            return  # reports: nothing durable changed
        accepted = {
            e.command_id: p for e in events if e.kind == "accepted" and (p := self.core.path(e.command_id))
        }
        try:
            self.journal.record(events, accepted, self.core.issued, self.core.base_pose)
        except JournalError as error:  # published all the same: a client must hear how it ended
            log.error("%s; the events go out, but a restart will not know them", error)

    def _flush(self, count: int) -> None:
        batch = [self._outbox.popleft() for _ in range(min(count, len(self._outbox)))]
        self._send(batch)
        self._flush_scheduled = bool(self._outbox)
        if self._flush_scheduled:
            self.bus.loop.call_soon(self._flush, FLUSH_BATCH)

    def _sample(self, sample: SensorSample) -> None:
        increment = self._coast.sample(sample)
        if increment is not None and self.core.account(increment):
            log.info("after the steerer's last odometry the robot drove %s: taken into the pose", increment)
        self._follow_samples()

    def _follow_samples(self) -> None:
        """Subscribe to `rcx/sensors` while the coast is accounted, undeclare once it is not: a
        sample per time base cost the drive-model more than half its CPU (docs/tools/bench.md)."""
        wanted = self._coast.accounting and not self.bus.closed
        if wanted and self._samples is None:
            self._samples = self.bus.subscribe(self.keys.sensors, SensorSample)
            self.bus.handle(self._samples, self._sample, "drive-model samples")
            log.info("following the RCX's samples to account the coast")
        elif not wanted and self._samples is not None:
            samples, self._samples = self._samples, None
            self.bus.spawn(samples.close(), "drive-model samples undeclared")

    def _send(self, effects: Sequence[AccessEffect]) -> None:
        for effect in effects:
            if isinstance(effect, LeaseEvent):
                log.info("lease %s: %s %s", effect.kind, effect.holder, effect.reason)
                self.bus.publish(self.keys.lease_event, effect)
                continue
            if isinstance(effect, EStopResume):
                log.info("e-stop resumed by %s", effect.by or "a client")
                self.bus.publish(self.keys.estop_resume, effect)
                continue
            if isinstance(effect, SteerSetup):
                self._coast.cancel()  # a new figure: too late to account a lost one's coasting
            if isinstance(effect, MotionEvent):
                reason = f" ({effect.reason})" if effect.reason else ""
                log.info("%s %s[%d]%s", effect.kind, effect.command_id, effect.figure_index, reason)
                self.bus.publish(self.keys.event(effect.kind), effect)
            elif isinstance(effect, MotionReport):
                self.bus.publish(self.keys.report, effect)
            elif isinstance(effect, MotorCommand):
                log.warning("steerer lost mid-figure: the RCX is told to brake")
                self.bus.publish(self.keys.motors, effect)
                self._coast.lost()
            else:
                self.bus.publish(self.keys.steer_command, effect)
        self._follow_samples()

    def _submit(self, request: SubmitPath, key_client: str | None = None) -> SubmitReply:
        """Checked, then journaled, then queued: a journal that cannot write (the disk is full)
        refuses the submit, and nothing has changed, neither the queue nor the file. The caller is
        the key's client (`drive/submit/<client>`) or, on the bare key, the request's own."""
        admitted = self.access.admit(request, key_client, time.time())
        if not isinstance(admitted, PathRecord):
            return admitted
        if self.journal is not None:
            try:
                self.journal.admit(admitted, self.core.issued_with(admitted))
            except JournalError as error:
                log.error("submit refused: %s", error)
                return Rejected("journal", f"{error.problem}: the path was not accepted ({error.way_out})")
        reply, effects = self.core.enqueue(admitted)
        self.publish(effects)
        return reply

    def _control(self, request: ControlRequest, key_client: str | None = None) -> ControlReply:
        reply, effects = self.access.control(request, key_client, time.time())
        self.publish_after_reply(effects)
        return reply

    def _submit_as(self, key: str, request: SubmitPath) -> SubmitReply:
        return self._submit(request, key.rsplit("/", 1)[-1])

    def _control_as(self, key: str, request: ControlRequest) -> ControlReply:
        return self._control(request, key.rsplit("/", 1)[-1])

    def _lease_as(self, key: str, request: LeaseRequest) -> LeaseReply:
        reply, effects = self.access.lease(request, key.rsplit("/", 1)[-1], time.time())
        self.publish(effects)
        return reply

    def _state(self, request: StateRequest) -> DriveState:
        return self.access.drive_state(request, time.time())

    def _check_in(self, raw: Raw) -> None:
        message = checked(raw)  # only on the client's own key (services/estop/guard.py)
        if message is not None:
            self.publish(self.access.on_check_in(message, self.bus.loop.time()))

    async def _clients(self) -> None:
        """Lapse leases and notice silent e-stop endpoints (the steerer and the RCX brake on their
        own; here the queue holds and the running figure pauses)."""
        while True:
            await asyncio.sleep(CLIENTS_PERIOD_S)
            try:
                self.publish(self.access.tick(time.time(), self.bus.loop.time()))
            except Exception:  # the loop must outlive any one failure
                log.exception("drive-model leases and e-stop")

    def _odometry(self, msg: SteerOdometry) -> None:
        self._heard = self.bus.loop.time()
        reports = self.core.on_odometry(msg)  # none: not the running figure's
        self.publish(reports)
        if reports:
            self._coast.odometry(msg)
        if reports and self._stall.stalled(msg, driven=self.core.moving):
            log.warning("%s[%d] %s", msg.command_id, msg.figure_index, self._stall.reason())
            self.publish(self.core.on_stalled(self._stall.reason()))

    async def _watchdog(self) -> None:
        """Fail a moving figure that gets no odometry: the steerer's or the RCX's loop is stuck
        (ZENOH-NOTES: a hung process keeps its liveliness token alive; only the loop can tell)."""
        while True:
            await asyncio.sleep(self.stall_timeout_s / 4)
            now = self.bus.loop.time()
            if self.core.drive_state().state != "MOVING":
                self._heard = now
            elif now - self._heard > self.stall_timeout_s:
                self._heard = now
                reason = f"no odometry for {self.stall_timeout_s:g} s while moving (steerer or RCX stalled)"
                log.warning(reason)
                try:
                    self.publish(self.core.on_stalled(reason))
                except Exception:  # the watchdog must outlive any one failure
                    log.exception("drive-model watchdog")

    def _rcx_event(self, event: RcxEvent) -> None:
        """The RCX's deadman braked: it got no motor command for its deadman's time bases although
        the steerer answers every sample. Its token may still be there (a stopped or hung process
        keeps it for the lease), so unless odometry comes again within `DEADMAN_GRACE_TIME_BASES`
        (a steerer that was only late goes on) the figure fails for the true cause, before the
        wheels that stand braked would read as a stall."""
        if event.kind != "deadman" or self.core.drive_state().state != "MOVING":
            return
        braked_at = self.bus.loop.time()
        grace_s = DEADMAN_GRACE_TIME_BASES * self._time_base_s
        self.bus.loop.call_later(grace_s, self._steerer_silent, braked_at, event.reason)

    def _steerer_silent(self, braked_at: float, deadman: str) -> None:
        if self.bus.closed or self._heard > braked_at or self.core.drive_state().state != "MOVING":
            return
        reason = f"the steerer stopped answering: the RCX's deadman says {deadman}"
        log.warning(reason)
        self.publish(self.core.on_stalled(reason))

    def _finished(self, msg: SteeringFinished) -> None:
        self.publish(self.core.on_finished(msg))

    def _presence(self, change: PresenceChange) -> None:
        service = change.key.rsplit("/", 1)[-1]
        if change.alive:
            self.alive.add(service)
        else:
            self.alive.discard(service)
            log.warning("%s is gone", service)
        steerer, rcx = "steerer" in self.alive, bool(self.alive & RCX_SERVICES)
        self.publish(self.core.on_presence(steerer=steerer, rcx=rcx))

    async def shutdown(self, reason: str) -> None:
        """End the running figure with `cancelled` (and every queued one), stop the steerer."""
        if self._watchdog_task is not None:
            self._watchdog_task.cancel()
        if self._clients_task is not None:
            self._clients_task.cancel()
        self.publish(self.core.shutdown(reason))
