"""Who may do what on one robot: identities, roles, the lease and the e-stop, in front of the
drive-model core (many clients, one robot).

Pure, like the core it guards: each call takes the request, the identity of the key it came on
(`drive/submit/<client>`: None on the bare key, where the request's own `client` field is taken,
unchecked: a loopback daemon trusts its clients) and the time; it returns the reply and the
effects to publish. The rules:

- Your own paths by default: cancel, clear, pause and resume act on the caller's paths (the
  running one only if it is the caller's); others' need the lease or the supervisor role, and the
  refusal says whose the path is. An observer may only look.
- The lease gives its holder the exclusive right to submit and control: others' submits are refused
  with who holds it and until when; they may still cancel their own paths. No lease: as before.
- A lapsed lease cancels its holder's queued paths; the running figure finishes or stops now, as
  the holder chose when acquiring.
- An e-stop (services/estop/) holds the queue and pauses the running figure; a resume is refused
  while an endpoint is pressed or silent, and clears the stop's latch once none is.
"""

from __future__ import annotations

from collections.abc import Mapping

import msgspec

from lejon_bus.errors import InvalidInput
from schemas.clients import ANONYMOUS, LeaseEvent, LeaseRequest, LeaseState, Role
from schemas.drive import (
    Cancel,
    Clear,
    ControlReply,
    ControlRequest,
    Done,
    DriveState,
    LeaseReply,
    MotionEvent,
    Pause,
    Rejected,
    Resume,
    StateRequest,
    SubmitPath,
    SubmitReply,
)
from schemas.estop import EStopCheckIn, EStopResume
from services.drive_model.core import DriveModelCore, Effect
from services.drive_model.history import PathRecord
from services.drive_model.leases import LeaseBook, name
from services.estop.core import EStopCore

AccessEffect = Effect | LeaseEvent | EStopResume
"""The core's effects, and the lease's events and the e-stop's resume (on their own keys)."""


class Roles:
    """The role of each client: named ones, and a default for everybody else (on a loopback daemon:
    operator, so that one user behaves as before)."""

    def __init__(self, named: Mapping[str, Role] | None = None, default: Role = "operator") -> None:
        self.named = dict(named or {})
        self.default: Role = default

    def of(self, client: str) -> Role:
        return self.named.get(client, self.default)


def identity(claimed: str, key_client: str | None) -> str:
    """The caller: the key's chunk (the router lets only that user query it), or on the bare key
    the request's `client`. A request may not name another client than its key's."""
    if key_client is None:
        return claimed
    if claimed not in (ANONYMOUS, key_client):
        raise InvalidInput("client", f"a request on {key_client!r}'s key may not speak as {claimed!r}")
    return key_client


class Access:
    def __init__(self, core: DriveModelCore, roles: Roles | None = None) -> None:
        self.core = core
        self.roles = roles or Roles()
        self.leases = LeaseBook()
        self.estop = EStopCore()

    # -- requests ---------------------------------------------------------------------------------

    def submit(
        self, request: SubmitPath, key_client: str | None, now: float
    ) -> tuple[SubmitReply, list[AccessEffect]]:
        admitted = self.admit(request, key_client, now)
        if not isinstance(admitted, PathRecord):
            return admitted, []
        reply, effects = self.core.enqueue(admitted)
        return reply, list(effects)

    def admit(self, request: SubmitPath, key_client: str | None, now: float) -> SubmitReply | PathRecord:
        """Who asks, whether they may drive, then the core's checks (`DriveModelCore.admit`):
        nothing changes; the adapter journals the path, then `enqueue`s it."""
        try:
            who = identity(request.client, key_client)
            self._may_drive(who, now)
        except InvalidInput as error:
            return Rejected(error.field, error.rule)
        if request.client != who:
            request = msgspec.structs.replace(request, client=who)
        return self.core.admit(request)

    def control(
        self, request: ControlRequest, key_client: str | None, now: float
    ) -> tuple[ControlReply, list[AccessEffect]]:
        try:
            who = identity(request.client, key_client)
            return self._control(request, who, now)
        except InvalidInput as error:
            return Rejected(error.field, error.rule), []

    def lease(
        self, request: LeaseRequest, key_client: str | None, now: float
    ) -> tuple[LeaseReply, list[AccessEffect]]:
        try:
            who = identity(request.client, key_client)
            events = self.leases.request(request, who, self.roles.of(who), now)
        except InvalidInput as error:
            return Rejected(error.field, error.rule), []
        return LeaseState(self.leases.lease(now)), list(events)

    def drive_state(self, request: StateRequest | None, now: float) -> DriveState:
        state = self.core.drive_state(request)
        return msgspec.structs.replace(
            state, lease=self.leases.lease(now), estop=self.estop.stopping, stopped=self.estop.stopped
        )

    # -- time and the e-stop ----------------------------------------------------------------------

    def tick(self, now: float, monotonic: float) -> list[AccessEffect]:
        """A lapsed lease (wall clock `now`) and silent e-stop endpoints (`monotonic`)."""
        effects: list[AccessEffect] = []
        was = self.estop.stopped
        if self.estop.tick(monotonic) and not was:
            effects += self._stop()
        lapsed = self.leases.lapse(now)
        if lapsed is None:
            return effects
        holder = lapsed.holder
        running = self.core.running
        mine = [p.command_id for p in self.core.queued() if p.client == holder]
        for command_id in mine:
            effects += self.core.control(Cancel(command_id))[1]
        ends = "finishes" if lapsed.on_lapse == "finish" else "stops now"
        if running is not None and running.client == holder:
            if lapsed.on_lapse == "stop":
                effects += self.core.control(Cancel(running.command_id))[1]
            else:
                self.core.end_after_figure(running.command_id)
        reason = (
            f"no keep-alive from {name(holder)} within {lapsed.ttl_s:g} s: its {len(mine)} queued "
            f"paths are cancelled and its running figure {ends}"
        )
        return [*effects, LeaseEvent("lapsed", holder, reason=reason)]

    def on_check_in(self, message: EStopCheckIn, monotonic: float) -> list[AccessEffect]:
        if self.estop.check_in(message, monotonic):
            return self._stop()
        return []

    # -- rules ------------------------------------------------------------------------------------

    def _may_drive(self, who: str, now: float) -> None:
        role = self.roles.of(who)
        if role == "observer":
            raise InvalidInput("client", f"{name(who)} is an observer: it may look, not drive")
        held = self.leases.held_by_other(who, now)
        if held is not None and role != "supervisor":
            raise InvalidInput("lease", held)

    def _over(self, who: str) -> bool:
        """May act on others' paths: the lease holder, or a supervisor."""
        return self.roles.of(who) == "supervisor" or self.leases.holds(who)

    def _control(
        self, request: ControlRequest, who: str, now: float
    ) -> tuple[ControlReply, list[AccessEffect]]:
        if isinstance(request, Cancel | Clear):
            if self.roles.of(who) == "observer":
                raise InvalidInput("client", f"{name(who)} is an observer: it may look, not control")
            return self._cancel(request, who)
        self._may_drive(who, now)
        if isinstance(request, Pause | Resume):
            running = self.core.running
            if running is not None and running.client != who and not self._over(who):
                verb = "pausing" if isinstance(request, Pause) else "resuming"
                raise InvalidInput(
                    "client",
                    f"the running path {running.command_id} is {name(running.client)}'s: {verb} it "
                    "needs the lease or the supervisor role",
                )
            if isinstance(request, Resume) and self.estop.stopped:
                return self._resume_stop(who)
        reply, effects = self.core.control(request)
        return reply, list(effects)

    def _cancel(self, request: Cancel | Clear, who: str) -> tuple[ControlReply, list[AccessEffect]]:
        running = self.core.running
        queued = self.core.queued()
        if isinstance(request, Cancel) and not request.all:
            assert request.command_id is not None
            path = self.core.path(request.command_id)
            if path is not None and path.client != who and not self._over(who):
                raise InvalidInput(
                    "command_id",
                    f"{request.command_id} is {name(path.client)}'s path: cancelling it needs the lease "
                    "or the supervisor role",
                )
            reply, effects = self.core.control(request)
            return reply, list(effects)
        everybody = self._over(who) or (
            all(p.client == who for p in queued) and (running is None or running.client == who)
        )
        if everybody:  # the core's own bulk cancel (quick for a full queue)
            reply, effects = self.core.control(request)
            return reply, list(effects)
        ids = [p.command_id for p in queued if p.client == who]
        if isinstance(request, Cancel) and running is not None and running.client == who:
            ids.insert(0, running.command_id)
        out: list[AccessEffect] = []
        affected: list[str] = []
        for command_id in ids:
            reply, effects = self.core.control(Cancel(command_id))
            if isinstance(reply, Done):
                affected += reply.affected
                out += effects
        return Done(self.core.drive_state(StateRequest(limit=0)).state, affected), out

    def _resume_stop(self, who: str) -> tuple[ControlReply, list[AccessEffect]]:
        stopping = self.estop.stopping
        if stopping:
            raise InvalidInput(
                "estop",
                f"the e-stop is held by {', '.join(stopping)}: release it there (or check in again), "
                "then resume",
            )
        self.estop.resume()
        effects: list[AccessEffect] = [EStopResume(who)]
        if self.core.drive_state(StateRequest(limit=0)).state == "PAUSED":
            self.core.hold = False
            reply, resumed = self.core.control(Resume())
            return reply, [*effects, *resumed, *self.core.release()]
        released = self.core.release()
        return Done(self.core.drive_state(StateRequest(limit=0)).state, []), [*effects, *released]

    def _stop(self) -> list[AccessEffect]:
        """The robot became stopped: the queue holds, the moving figure pauses (its motors are
        braked by the steerer and the RCX already; the figure may go on after a resume)."""
        self.core.hold = True
        if not self.core.moving:
            return []
        _, effects = self.core.control(Pause())
        reason = f"e-stop: {self.estop.reason}"
        return [
            msgspec.structs.replace(e, reason=reason)
            if isinstance(e, MotionEvent) and e.kind == "paused"
            else e
            for e in effects
        ]
