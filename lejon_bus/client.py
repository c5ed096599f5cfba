"""The async client library: queue figure paths on a robot, follow its events and reports.

Usage::

    async with LejonClient("didi", BusOptions.for_client()) as client:
        handle = await client.submit([Translate(100.0), Rotate(90.0)])   # Refused(field, rule)
        for event in await handle.finished(timeout=60.0):                 # one terminal per figure
            print(event.kind, event.figure_index, event.global_pose)
        async for report in client.reports():                             # every time base
            ...

The client subscribes to every event of the robot when it connects, before it sends anything, so
a path's events are never missed, not even those that overtake the submit's reply, however many
paths are in flight: events of an id this client is submitting are held for it until the reply;
while a submit without an id is in flight (the daemon chooses the id), every unknown id's events
are held, up to `UNCLAIMED_EVENTS`. Beyond that bound the handles of those submits fail with
`EventsLost` — a lost event raises, it never passes unnoticed. Nothing answering a query within
the timeout is `NoDaemon`.

When the drive-model's token goes (it died, or the client's link was cut beyond zenoh's lease),
a waiting handle fails with `NoDaemon` only if it does not come back within `reconnect_grace`
seconds; when it comes back, the client asks `status` for every path it has not seen end and
delivers the terminal events it missed meanwhile (to the handles and to `event_feed()`), so a
path that finished during a cut is reported finished, not lost.
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
import getpass
import itertools
import json
import logging
import os
import re
import socket
from collections.abc import AsyncIterator, Sequence
from typing import Any

import msgspec
import zenoh

from lejon_bus.bridge import Bus, ErrorReply, NoReply, PresenceChange, Raw, Subscription
from lejon_bus.codec import decode
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Keys, check_client
from lejon_bus.session import BusOptions, make_config
from schemas.clients import (
    Lease,
    LeaseAcquire,
    LeaseEvent,
    LeaseKeepAlive,
    LeaseRequest,
    LeaseReturn,
    LeaseState,
    LeaseStatus,
    LeaseTake,
    OnLapse,
)
from schemas.drive import (
    STATE_PAGE,
    TERMINAL_EVENTS,
    Accepted,
    Cancel,
    Clear,
    ControlReply,
    ControlRequest,
    Done,
    DriveState,
    MotionEvent,
    MotionReport,
    PathStatus,
    Pause,
    Rejected,
    ResetPose,
    Resume,
    StateRequest,
    StatusReply,
    StatusRequest,
    SubmitPath,
    SubmitReply,
)
from schemas.drive import LeaseReply as LeaseReplyType
from schemas.estop import EStopCheckIn, EStopEvent
from schemas.figures import Figure, Frame
from schemas.rcx import TruthPose

log = logging.getLogger("lejon.client")

DEFAULT_TIMEOUT_S = 2.0
RECONNECT_GRACE_S = 10.0
"""How long a lost drive-model may take to come back before its waiting handles fail: zenoh's
default lease, the time a silent link takes to be declared dead, once more."""
TRACKED_PATHS = 1000
"""The most recent paths whose terminal events the client follows (for `event_feed`): after a
reconnect it asks `status` for those it has not seen end."""
UNCLAIMED_EVENTS = 100_000
"""Events of unknown ids held while submits without an id are in flight (the daemon picks their
ids, so any unknown id may be theirs); beyond it the oldest are dropped and those submits'
handles fail with EventsLost. Events for ids this client chose are always held, unbounded: at
most the drive-model's queue limit of figures can be in flight."""


class ClientError(Exception):
    """Base of the client's errors."""


class Refused(ClientError):
    """The drive-model refused the request (Rejected): nothing changed."""

    def __init__(self, field: str, rule: str) -> None:
        super().__init__(f"{field}: {rule}")
        self.field = field
        self.rule = rule


class Leased(Refused):
    """Another client holds the robot's lease: the rule says who and until when."""


class NoDaemon(ClientError):
    """No daemon could be reached, or none answered within the timeout."""


class LoginRefused(ClientError):
    """Something listens at the endpoint but refused the session: wrong user or password, TLS
    settings that do not match, or not a zenoh router (zenoh says only "unable to connect")."""


def default_identity(options: BusOptions | None = None) -> str:
    """Who this client is when it does not say (`--as`): `LEJON_CLIENT`, else the zenoh user of a
    config that logs in (behind the secure router the identity is the user's), else user@host."""
    named = os.environ.get("LEJON_CLIENT")
    if named:
        return named
    if options is not None and (options.config_file is not None or options.extra):
        with contextlib.suppress(zenoh.ZError, ValueError, InvalidInput):
            user = json.loads(make_config(options).get_json("transport/auth/usrpwd/user"))
            if isinstance(user, str) and user:
                return user
    try:
        user = getpass.getuser()
    except (KeyError, OSError):
        user = "user"
    raw = f"{user}@{socket.gethostname().split('.')[0]}"
    return re.sub(r"[^A-Za-z0-9_.@-]", "-", raw).lstrip("@")[:64] or "user"


class EventsLost(ClientError):
    """Raised by a handle some of whose events the client had to drop (`UNCLAIMED_EVENTS`)."""


class PathHandle:
    """One accepted path: its events as they arrive, and its end."""

    def __init__(self, accepted: Accepted) -> None:
        self.accepted = accepted
        self.events: list[MotionEvent] = []
        """Every event of this path so far, in arrival order."""
        self._terminal: dict[int, MotionEvent] = {}
        self._changed = asyncio.Event()
        self._error: ClientError | None = None
        for event in accepted.terminal:  # a retry: the outcome so far, which went by before we asked
            self._add(event)

    @property
    def command_id(self) -> str:
        return self.accepted.command_id

    @property
    def done(self) -> bool:
        """Every figure has its terminal event (finished, cancelled or failed)."""
        return len(self._terminal) >= self.accepted.figure_count

    def _add(self, event: MotionEvent) -> None:
        if event.kind in TERMINAL_EVENTS:
            if event.figure_index in self._terminal:
                return  # already known from a retry's reply
            self._terminal[event.figure_index] = event
        self.events.append(event)
        self._changed.set()

    def _fail(self, error: ClientError) -> None:
        self._error = error
        self._changed.set()

    def _back(self) -> None:
        """The drive-model answers again: a `NoDaemon` no longer holds."""
        if isinstance(self._error, NoDaemon):
            self._error = None

    def _check(self) -> None:
        if self._error is not None and not self.done:
            raise self._error

    async def finished(self, timeout: float | None = None) -> list[MotionEvent]:
        """The terminal event of every figure, in figure order; TimeoutError after `timeout` s,
        NoDaemon when the drive-model goes away before."""
        async with asyncio.timeout(timeout):
            while not self.done:
                self._check()
                self._changed.clear()
                await self._changed.wait()
        return [self._terminal[i] for i in sorted(self._terminal)]

    async def stream(self, timeout: float | None = None) -> AsyncIterator[MotionEvent]:
        """This path's events as they come (those already received first), until the last terminal."""
        seen = 0
        async with asyncio.timeout(timeout):
            while True:
                while seen < len(self.events):
                    seen += 1
                    yield self.events[seen - 1]
                if self.done:
                    return
                self._check()
                self._changed.clear()
                await self._changed.wait()


class EventFeed:
    """Every event of the robot from now on, and after a reconnect the terminal events missed
    meanwhile (from `status`, each once), as an async iterator; `close()` it when done."""

    def __init__(self, client: LejonClient) -> None:
        self._client = client
        self._queue: asyncio.Queue[MotionEvent] = asyncio.Queue()

    def __aiter__(self) -> EventFeed:
        return self

    async def __anext__(self) -> MotionEvent:
        return await self._queue.get()

    def _put(self, event: MotionEvent) -> None:
        self._queue.put_nowait(event)

    async def close(self) -> None:
        self._client._feeds.discard(self)

    async def __aenter__(self) -> EventFeed:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


class Activity:
    """An async iterator of MotionEvent | MotionReport, decoded by key from one raw subscription."""

    def __init__(self, sub: Subscription[Raw]) -> None:
        self._sub = sub

    def __aiter__(self) -> Activity:
        return self

    async def __anext__(self) -> MotionEvent | MotionReport:
        async for raw in self._sub:
            try:
                if "/drive/event/" in raw.key:
                    return decode(raw.payload, MotionEvent)
                return decode(raw.payload, MotionReport)
            except InvalidInput as error:
                log.warning("refused message on %s: %s: %s", raw.key, error.field, error.rule)
        raise StopAsyncIteration

    async def close(self) -> None:
        await self._sub.close()

    async def __aenter__(self) -> Activity:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


class LejonClient:
    """A connection to one robot's drive-model over zenoh; use it as an async context manager."""

    def __init__(
        self,
        robot: str = "didi",
        options: BusOptions | None = None,
        *,
        timeout: float = DEFAULT_TIMEOUT_S,
        bus: Bus | None = None,
        reconnect_grace: float = RECONNECT_GRACE_S,
        client: str | None = None,
    ) -> None:
        """`bus`: join an already open bus (it stays open when the client closes); `client`: who
        asks (default: `default_identity`); every request goes on that client's own keys."""
        self.keys = Keys(robot)
        self.options = options or BusOptions.for_client()
        self.client = client if client is not None else default_identity(self.options)
        check_client(self.client)
        self.timeout = timeout
        self.reconnect_grace = reconnect_grace
        self._feeds: set[EventFeed] = set()
        self._ends: collections.OrderedDict[str, set[int]] = collections.OrderedDict()
        """The terminal events seen of the most recent paths (`TRACKED_PATHS`), by id."""
        self._ended: set[str] = set()
        """Of those, the paths `status` said have ended."""
        self._gone: asyncio.Task[None] | None = None
        self._bus = bus
        self._own_bus = bus is None
        self._handles: dict[str, PathHandle] = {}
        self._held: dict[str, list[MotionEvent]] = {}
        """Events of the ids this client is submitting, until the reply names the handle."""
        self._unclaimed: collections.OrderedDict[str, list[MotionEvent]] = collections.OrderedDict()
        """Events of unknown ids, kept only while a submit without an id is in flight."""
        self._unclaimed_count = 0
        self._anonymous: set[int] = set()
        """Tokens of the submits without an id in flight; `_lossy`: those in flight at a drop."""
        self._lossy: set[int] = set()
        self._tokens = itertools.count()
        self._subscriptions: list[Subscription[Any]] = []

    @property
    def bus(self) -> Bus:
        if self._bus is None:
            raise ClientError("the client is not connected: use `async with LejonClient(...)`")
        return self._bus

    async def __aenter__(self) -> LejonClient:
        if self._bus is None:
            try:
                self._bus = await Bus.open(self.options)
            except zenoh.ZError as error:
                raise await why_not_joined(self.options, error) from error
        events = self._track(self.bus.subscribe(self.keys.events, MotionEvent))
        self.bus.spawn(self._dispatch(events), f"client events of {self.keys.robot}")
        presence = self._track(self.bus.watch_alive(self.keys.alive("drive-model")))
        self.bus.spawn(self._watch_daemon(presence), f"client presence of {self.keys.robot}")
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()

    async def close(self) -> None:
        if self._bus is None:
            return
        bus, self._bus = self._bus, None
        if self._own_bus:
            await bus.close()
        else:
            for sub in self._subscriptions:
                await sub.close()
        self._subscriptions.clear()

    # -- paths ----------------------------------------------------------------------------------------

    async def submit(
        self, figures: Sequence[Figure], command_id: str | None = None, frame: Frame = "path"
    ) -> PathHandle:
        """Queue a path (`frame`: SubmitPath.frame); Refused(field, rule) when the drive-model rejects it."""
        token = next(self._tokens)
        if command_id is None:
            self._anonymous.add(token)
        elif command_id not in self._handles:
            self._held.setdefault(command_id, [])
        try:
            request = SubmitPath(list(figures), command_id, frame=frame, client=self.client)
            reply = await self._query(self.keys.submit_as(self.client), request, SubmitReply)
        except BaseException:
            self._submitted(token, command_id, None)
            raise
        held, lossy = self._submitted(
            token, command_id, None if isinstance(reply, Rejected) else reply.command_id
        )
        if isinstance(reply, Rejected):
            raise _refused(reply)
        handle = self._handles.get(reply.command_id)
        if handle is None:  # a retry of a path submitted by this client keeps its handle
            handle = self._handles[reply.command_id] = PathHandle(reply)
            for event in held:
                handle._add(event)
            if lossy:
                lost = f"over {UNCLAIMED_EVENTS} events of unknown paths came while it was submitted"
                handle._fail(EventsLost(f"{reply.command_id}: {lost}; some of its events may be lost"))
        else:
            handle._back()
            for event in reply.terminal:
                handle._add(event)
        return handle

    async def status(self, command_id: str) -> PathStatus:
        """Where the path with this id is: queued, running, ended (with its terminal events) or unknown."""
        reply = await self._query(self.keys.status, StatusRequest(command_id), StatusReply)
        if isinstance(reply, Rejected):
            raise Refused(reply.field, reply.rule)
        assert isinstance(reply, PathStatus)
        return reply

    # -- control --------------------------------------------------------------------------------------

    async def pause(self) -> Done:
        """Pause the running figure (this client's own, or anyone's with the lease or as supervisor)."""
        return await self._control(Pause(self.client))

    async def resume(self) -> Done:
        """Resume the paused figure; after an e-stop, once every endpoint has released it."""
        return await self._control(Resume(self.client))

    async def cancel(self, command_id: str | None = None, *, all: bool = False) -> Done:
        """Cancel one path (running or queued) by id, or with all=True every path of this client
        (everybody's with the lease or as supervisor)."""
        return await self._control(Cancel(command_id, all, self.client))

    async def clear(self) -> Done:
        """Drop this client's queued paths that have not started (everybody's with the lease)."""
        return await self._control(Clear(self.client))

    async def reset_pose(self) -> Done:
        return await self._control(ResetPose(self.client))

    # -- the lease --------------------------------------------------------------------------------

    async def acquire_lease(self, ttl_s: float = 10.0, on_lapse: OnLapse = "stop") -> Lease:
        """The exclusive right to submit and control, until `ttl_s` after the last keep-alive;
        Leased (who holds it, until when) when another client holds it."""
        return await self._lease_request(LeaseAcquire(ttl_s, on_lapse, self.client))

    async def take_lease(self, ttl_s: float = 10.0, on_lapse: OnLapse = "stop") -> Lease:
        """A supervisor takes the lease from its holder, who is told (LeaseEvent `taken`)."""
        return await self._lease_request(LeaseTake(ttl_s, on_lapse, self.client))

    async def keep_lease(self) -> Lease:
        return await self._lease_request(LeaseKeepAlive(self.client))

    async def return_lease(self) -> None:
        await self._lease_request(LeaseReturn(self.client), held=False)

    async def lease_status(self) -> Lease | None:
        """Who holds the lease now (None: nobody)."""
        reply = await self._query(self.keys.lease_as(self.client), LeaseStatus(self.client), LeaseReplyType)
        if isinstance(reply, Rejected):
            raise _refused(reply)
        assert isinstance(reply, LeaseState)
        return reply.lease

    @contextlib.asynccontextmanager
    async def lease(self, ttl_s: float = 10.0, on_lapse: OnLapse = "stop") -> AsyncIterator[Lease]:
        """Acquire the lease, keep it alive (three times per `ttl_s`) and return it on the way out."""
        lease = await self.acquire_lease(ttl_s, on_lapse)

        async def keep() -> None:
            while True:
                await asyncio.sleep(ttl_s / 3)
                try:
                    await self.keep_lease()
                except Refused as error:  # taken or lapsed: nothing left to keep
                    log.warning("lease lost: %s", error.rule)
                    return

        task = self.bus.spawn(keep(), f"lease keep-alive of {self.client}")
        try:
            yield lease
        finally:
            task.cancel()
            with contextlib.suppress(ClientError):
                await self.return_lease()

    def lease_events(self) -> Subscription[LeaseEvent]:
        """The lease's events from now on (`taken` tells the displaced holder)."""
        return self._track(self.bus.subscribe(self.keys.lease_event, LeaseEvent))

    def estop_events(self) -> Subscription[EStopEvent]:
        """What the steerer and the RCX did on an e-stop (stopped, released, resumed)."""
        return self._track(self.bus.subscribe(self.keys.estop_events, EStopEvent))

    def estop(self, timeout_s: float = 1.0, *, stop_on_exit: bool = True) -> EStopEndpoint:
        """An e-stop endpoint of this client (`async with client.estop() as stop: stop.press()`)."""
        return EStopEndpoint(self.bus, self.keys, self.client, timeout_s, stop_on_exit=stop_on_exit)

    async def _lease_request(self, request: LeaseRequest, held: bool = True) -> Lease:
        reply = await self._query(self.keys.lease_as(self.client), request, LeaseReplyType)
        if isinstance(reply, Rejected):
            raise _refused(reply)
        assert isinstance(reply, LeaseState)
        if held and reply.lease is None:
            raise ClientError("the drive-model answered without a lease")
        return reply.lease if reply.lease is not None else Lease("", 0.0, "")

    async def state(self, offset: int = 0, limit: int = STATE_PAGE) -> DriveState:
        """The state and one page of the queue: `limit` queued paths from `offset`; InvalidInput
        for a page out of range (limit at most 100)."""
        try:
            request = msgspec.convert({"offset": offset, "limit": limit}, StateRequest)
        except msgspec.ValidationError as error:
            raise InvalidInput.from_msgspec(error) from error
        result: DriveState = await self._query(self.keys.state, request, DriveState)
        return result

    # -- streams --------------------------------------------------------------------------------------

    def event_feed(self) -> EventFeed:
        """Every event of the robot from now on, and the terminal events missed while the link was
        down (asked for when the drive-model is back): what `lejon watch --events` prints."""
        feed = EventFeed(self)
        self._feeds.add(feed)
        return feed

    def events(self) -> Subscription[MotionEvent]:
        """Every event of the robot from now on (an async iterator; `async with` it, or `close()` it)."""
        return self._track(self.bus.subscribe(self.keys.events, MotionEvent))

    def reports(self) -> Subscription[MotionReport]:
        """Every MotionReport from now on; telemetry: a slow reader loses the oldest."""
        return self._track(self.bus.subscribe(self.keys.report, MotionReport))

    def activity(self) -> Activity:
        """Reports and events from now on, in the order the drive-model published them (one
        subscription on `drive/**`: separate `events()` and `reports()` streams may interleave)."""
        sub = self._track(self.bus.subscribe_raw(self.keys.key("drive/**")))
        return Activity(sub)

    def truth(self) -> Subscription[TruthPose]:
        """The simulator's ground-truth pose of every sample (simulator only)."""
        return self._track(self.bus.subscribe(self.keys.truth, TruthPose))

    # -- internals ------------------------------------------------------------------------------------

    def _track(self, sub: Subscription[Any]) -> Subscription[Any]:
        self._subscriptions.append(sub)
        return sub

    async def _dispatch(self, events: Subscription[MotionEvent]) -> None:
        async for event in events:
            if self._seen(event):  # a terminal event caught up before it came: not twice
                for feed in self._feeds:
                    feed._put(event)
            handle = self._handles.get(event.command_id)
            if handle is not None:
                handle._add(event)
            elif (held := self._held.get(event.command_id)) is not None:
                held.append(event)
            elif self._anonymous:
                self._hold_unclaimed(event)

    def _submitted(
        self, token: int, command_id: str | None, claimed: str | None
    ) -> tuple[list[MotionEvent], bool]:
        """A submit's reply came (naming the id `claimed`) or it failed: its held events, and
        whether some may have been dropped while it was in flight."""
        self._anonymous.discard(token)
        lossy = token in self._lossy
        self._lossy.discard(token)
        held = self._held.pop(command_id, []) if command_id is not None else []
        if claimed is not None and not held:
            held = self._unclaimed.pop(claimed, [])
        if not self._anonymous:  # nobody may still claim an unknown id's events: they are others'
            self._unclaimed.clear()
            self._unclaimed_count = 0
        return held, lossy

    def _hold_unclaimed(self, event: MotionEvent) -> None:
        self._unclaimed.setdefault(event.command_id, []).append(event)
        self._unclaimed_count += 1
        while self._unclaimed_count > UNCLAIMED_EVENTS:
            _, dropped = self._unclaimed.popitem(last=False)
            self._unclaimed_count -= len(dropped)
            self._lossy |= self._anonymous
            log.warning("dropped %d events of an unknown path (over %d held)", len(dropped), UNCLAIMED_EVENTS)

    def _seen(self, event: MotionEvent) -> bool:
        """Follow the path's terminal events; False for one already seen (a caught-up one)."""
        ends = self._ends.setdefault(event.command_id, set())
        self._ends.move_to_end(event.command_id)
        while len(self._ends) > TRACKED_PATHS:
            oldest, _ = self._ends.popitem(last=False)
            self._ended.discard(oldest)
        if event.kind not in TERMINAL_EVENTS:
            return True
        if event.figure_index in ends:
            return False
        ends.add(event.figure_index)
        return True

    async def _watch_daemon(self, presence: Subscription[PresenceChange]) -> None:
        """A handle must not wait forever for a drive-model that is gone (its paths died with it),
        nor fail for a link that comes back within `reconnect_grace`: then what was missed is
        asked for (`_catch_up`)."""
        async for change in presence:
            if not change.alive:
                if self._gone is None or self._gone.done():
                    self._gone = self.bus.spawn(self._give_up(), f"client grace of {self.keys.robot}")
                continue
            if self._gone is not None:
                self._gone.cancel()
                self._gone = None
                for handle in self._handles.values():
                    handle._back()
                self.bus.spawn(self._catch_up(), f"client catch-up of {self.keys.robot}")

    async def _give_up(self) -> None:
        await asyncio.sleep(self.reconnect_grace)
        gone = NoDaemon(
            f"the drive-model of robot {self.keys.robot!r} went away "
            f"(not back within {self.reconnect_grace:g} s)"
        )
        for handle in self._handles.values():
            handle._fail(gone)

    async def _catch_up(self) -> None:
        """After a reconnect: `status` of every path not seen to end; the terminal events missed go
        to the handles and the feeds, each once."""
        waiting = [h.command_id for h in self._handles.values() if not h.done]
        followed = [cid for cid in self._ends if cid not in self._ended]
        for command_id in dict.fromkeys(waiting + followed):
            try:
                status = await self.status(command_id)
            except ClientError as error:
                log.warning("after a reconnect, the status of %s could not be asked: %s", command_id, error)
                return
            if status.status == "ended":
                self._ended.add(command_id)
            handle = self._handles.get(command_id)
            for event in status.terminal:
                if handle is not None:
                    handle._add(event)
                if self._seen(event):
                    for feed in self._feeds:
                        feed._put(event)

    async def _control(self, request: ControlRequest) -> Done:
        reply = await self._query(self.keys.control_as(self.client), request, ControlReply)
        if isinstance(reply, Rejected):
            raise _refused(reply)
        assert isinstance(reply, Done)
        return reply

    async def _query(self, key: str, request: Any, reply_type: Any) -> Any:
        try:
            return await self.bus.query(key, request, reply_type, timeout=self.timeout)
        except NoReply as error:
            raise NoDaemon(
                f"no lejon daemon for robot {self.keys.robot!r} answered within {error.timeout:g} s "
                f"(or the router's access control denies {key} to this user)"
            ) from error
        except ErrorReply as error:
            raise ClientError(str(error)) from error


def _refused(reply: Rejected) -> Refused:
    if reply.field == "lease":
        return Leased(reply.field, reply.rule)
    return Refused(reply.field, reply.rule)


class EStopEndpoint:
    """An e-stop endpoint: it checks in four times per `timeout_s` on `estop/endpoint/<client>`; the
    steerer and the RCX stop the robot when it presses, or when a check-in is missed (this process
    hangs, its network goes). Used as an async context manager; on the way out it presses and
    leaves (`stop_on_exit`), or just leaves. A stop ends only when released here and resumed."""

    def __init__(
        self, bus: Bus, keys: Keys, client: str, timeout_s: float = 1.0, *, stop_on_exit: bool = True
    ) -> None:
        self.bus = bus
        self.keys = keys
        self.client = client
        self.timeout_s = timeout_s
        self.stop_on_exit = stop_on_exit
        self.pressed = False
        self._task: asyncio.Task[None] | None = None
        try:  # bad values are refused here, before anything is sent
            msgspec.convert({"endpoint": client, "timeout_s": timeout_s}, EStopCheckIn)
        except msgspec.ValidationError as error:
            raise InvalidInput.from_msgspec(error) from error

    def check_in(self, *, leave: bool = False) -> None:
        message = EStopCheckIn(self.client, self.timeout_s, self.pressed, leave)
        self.bus.publish(self.keys.estop_endpoint(self.client), message)

    def press(self) -> None:
        """Stop the robot now (the steerer and the RCX brake within one time base)."""
        self.pressed = True
        self.check_in()

    def release(self) -> None:
        """This endpoint no longer stops the robot; it moves again only after a resume."""
        self.pressed = False
        self.check_in()

    async def __aenter__(self) -> EStopEndpoint:
        self.check_in()

        async def beat() -> None:
            while True:
                await asyncio.sleep(self.timeout_s / 4)
                self.check_in()

        self._task = self.bus.spawn(beat(), f"estop check-in of {self.client}")
        return self

    async def __aexit__(self, *exc: object) -> None:
        if self._task is not None:
            self._task.cancel()
        if self.stop_on_exit:
            self.pressed = True
        with contextlib.suppress(Exception):
            self.check_in(leave=True)


async def why_not_joined(options: BusOptions, error: zenoh.ZError) -> ClientError:
    """Zenoh fails the same way for an absent router and a refused login: tell them apart by
    whether anything accepts a TCP connection at the endpoints."""
    try:
        endpoints: list[str] = json.loads(make_config(options).get_json("connect/endpoints"))
    except (zenoh.ZError, ValueError, InvalidInput):
        endpoints = []
    shown = ", ".join(endpoints) or "the configured endpoints"
    detail = str(error).split(" at /")[0].strip()  # zenoh appends its source location
    listening = [ep for ep in endpoints if await asyncio.to_thread(_accepts, ep)]
    if listening:
        return LoginRefused(
            f"{', '.join(listening)} accepts connections but refused this session: a wrong user or "
            "password, TLS settings that do not match (a tls/ endpoint, root_ca_certificate), or not a "
            f"zenoh router ({detail})"
        )
    return NoDaemon(f"cannot reach a lejon daemon at {shown}: nothing listens there ({detail})")


def _accepts(endpoint: str, timeout: float = 0.5) -> bool:
    """Whether a TCP connection to a tcp/ or tls/ endpoint `HOST:PORT` is accepted."""
    protocol, _, address = endpoint.partition("/")
    if protocol not in ("tcp", "tls"):
        return False
    host, _, port = address.split("#")[0].split("?")[0].rpartition(":")
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=timeout):
            return True
    except (OSError, ValueError):
        return False
