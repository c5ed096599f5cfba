"""The asyncio bridge: one zenoh session driven from one asyncio loop.

zenoh-python is synchronous: its callbacks run on zenoh's threads. This module hands what they
receive to the loop (`loop.call_soon_threadsafe`, one wake-up per batch, never blocking on the
loop), into bounded queues whose overflow policy is the key's `Delivery` (lejon_bus.keys):

- RELIABLE (commands, replies, events, the RCX clock): put with CongestionControl.BLOCK; a full
  queue blocks the zenoh callback thread (backpressure), nothing is dropped.
- LATEST (telemetry: reports, odometry, truth): put with CongestionControl.DROP; a full queue drops
  its oldest message (counted in `Subscription.dropped`).
- FANOUT (events to clients): put with CongestionControl.BLOCK by the bus's fan-out thread
  (`FanOut`), never from the loop; received as RELIABLE, with room for a whole burst. A subscriber
  that stops reading holds up that thread (and the events of every client) until zenoh closes its
  link (`wait_before_close`, 5 s); the loop never waits for it, and nobody else loses an event.

Usage::

    async with Bus(BusOptions.for_daemon()) as bus:                # or Bus(session=...) to adopt one
        bus.publish(keys.event("finished"), event)                # encode + put, policy by key
        async with bus.subscribe(keys.events, MotionEvent) as events:  # closed on leaving
            async for msg in events:                               # decoded; bad ones logged, skipped
                ...
        reply = await bus.query(keys.submit, SubmitPath(...), SubmitReply, timeout=2.0)
        bus.serve(keys.submit, SubmitPath, handle_submit, on_invalid=lambda e: Rejected(e.field, e.rule))
        bus.serve_empty(keys.state, current_state)                 # a query without payload
        bus.declare_token(keys.alive("steerer"))
        async for change in bus.watch_alive(keys.alive_all):       # PresenceChange(key, alive)
            ...
        bus.spawn(serve_forever(), "name")                         # a task of the bus's TaskGroup

The bus owns an asyncio.TaskGroup (entered with the bus, left when it closes), as anyio's task
groups and aiomqtt's client do: every task it spawns belongs to it and is cancelled on close; a
task that fails is logged, cancels the others and the task that opened the bus, and is raised
(in an ExceptionGroup) where the bus closes, so a daemon learns that a service died.

Within one bus, a publication reaches the bus's own subscriptions directly on the loop (decoded
from the same bytes, in publication order) and goes through zenoh only to other sessions
(`Locality.REMOTE`): services of one process, e.g. a lockstep loop, do not pay two zenoh thread
hops and two loop wake-ups per message. A local delivery never blocks the loop: a full RELIABLE
queue takes the message all the same (it is the loop itself that will read it).

Rules kept here: every queryable finalises each query (replied or not, also on errors and at
close); every query has a timeout (NoReply); callbacks never touch a closed loop; `close()`
undeclares everything, waits for the drop hooks (bounded), then closes the session. Handlers of
`serve` run on the loop, one query at a time per key, in arrival order; an exception in a handler
is logged and answered with an error reply, it never escapes. The thread → loop hand-off itself
is `lejon_bus.channel.Channel`.
"""

from __future__ import annotations

import asyncio
import contextlib
import inspect
import logging
import threading
from collections.abc import AsyncIterator, Awaitable, Callable
from dataclasses import dataclass
from types import TracebackType
from typing import Any, Generic, TypeVar, overload

import zenoh

from lejon_bus.channel import Channel
from lejon_bus.codec import ENCODING, decode, encode
from lejon_bus.errors import InvalidInput
from lejon_bus.fanout import FANOUT_CAPACITY, FanOut
from lejon_bus.keys import Delivery, delivery_of, in_turn
from lejon_bus.session import BusOptions, open_session

log = logging.getLogger("lejon.bus")

T = TypeVar("T")
R = TypeVar("R")

RELIABLE_CAPACITY = 4096
LATEST_CAPACITY = 256
DROP_HOOK_TIMEOUT_S = 2.0

_CONGESTION = {
    Delivery.RELIABLE: zenoh.CongestionControl.BLOCK,
    Delivery.LATEST: zenoh.CongestionControl.DROP,
    Delivery.FANOUT: zenoh.CongestionControl.BLOCK,
}


class BusError(Exception):
    """A bus operation that did not succeed (the key says where)."""


class NoReply(BusError):
    """Nobody answered a query within its timeout (no daemon, or a queryable that is gone)."""

    def __init__(self, key: str, timeout: float) -> None:
        super().__init__(f"no reply on {key} within {timeout:g} s")
        self.key = key
        self.timeout = timeout


class ErrorReply(BusError):
    """The queryable answered with an error (an exception in its handler)."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(f"error reply on {key}: {message}")
        self.key = key
        self.message = message


@dataclass(frozen=True)
class Raw:
    """An undecoded sample: its key and JSON bytes (for taps, capture and tools)."""

    key: str
    payload: bytes
    encoding: str = ENCODING


@dataclass(frozen=True)
class PresenceChange:
    key: str
    alive: bool


class Subscription(Generic[T]):
    """Decoded messages of one key expression, as an async iterator; ends when closed."""

    def __init__(self, bus: Bus, key: str, channel: Channel[T]) -> None:
        self._bus = bus
        self.key = key
        self._channel = channel
        self._entity: Any = None
        self._key_expr = zenoh.KeyExpr(key)
        self._local: Callable[[str, bytes], object] | None = None
        """Delivers a publication of this bus on the loop (data subscriptions only)."""
        self._dropped_hook = threading.Event()
        self.invalid = 0
        """Messages refused by the codec (logged, never delivered)."""

    @property
    def dropped(self) -> int:
        return self._channel.dropped

    def __aiter__(self) -> AsyncIterator[T]:
        return self

    async def __anext__(self) -> T:
        return await self._channel.get()

    async def get(self, timeout: float) -> T:
        """The next message within `timeout` seconds (TimeoutError otherwise)."""
        async with asyncio.timeout(timeout):
            return await self._channel.get()

    def get_nowait(self) -> T | None:
        return self._channel.get_nowait()

    def pending(self) -> int:
        return len(self._channel)

    async def close(self) -> None:
        await self._bus._undeclare(self)

    async def __aenter__(self) -> Subscription[T]:
        return self

    async def __aexit__(self, *exc: object) -> None:
        await self.close()


class Bus:
    """A zenoh session, the asyncio loop it delivers to and the TaskGroup of its tasks; closing it
    closes the session. `async with Bus(options)` opens it (or adopts `session`)."""

    def __init__(self, options: BusOptions | None = None, *, session: zenoh.Session | None = None) -> None:
        self.options = options or BusOptions()
        self._session = session
        self._loop: asyncio.AbstractEventLoop | None = None
        self._group: asyncio.TaskGroup | None = None
        self._publishers: dict[str, zenoh.Publisher] = {}
        self._subscriptions: list[Subscription[Any]] = []
        self._local: dict[str, list[Callable[[str, bytes], object]]] = {}
        """Per published key, the deliveries to this bus's own subscriptions that match it."""
        self._tokens: list[zenoh.LivelinessToken] = []
        self._tasks: set[asyncio.Task[None]] = set()
        self._closed = False
        self._fanout: FanOut | None = None
        """Made at the first FANOUT put."""
        self._fanned: set[str] = set()
        """The keys published FANOUT."""
        self._in_turn: set[str] = set()
        """The keys published behind the FANOUT puts still queued (`KeySpec.in_turn`)."""
        self._fanout_reported = 0.0

    @property
    def fanout(self) -> FanOut | None:
        """The fan-out thread's queue and counts (None: nothing FANOUT was published)."""
        return self._fanout

    @classmethod
    async def open(cls, options: BusOptions) -> Bus:
        """An open bus without a block: the same as entering `Bus(options)`; `close()` it."""
        bus = cls(options)
        await bus._start()
        return bus

    async def _start(self) -> None:
        """Open the session off the loop (zenoh.open blocks while it connects), enter the TaskGroup."""
        if self._loop is not None:
            raise BusError("the bus is open already")
        self._loop = asyncio.get_running_loop()
        if self._session is None:
            self._session = await asyncio.to_thread(open_session, self.options)
        group = asyncio.TaskGroup()
        await group.__aenter__()
        self._group = group

    async def __aenter__(self) -> Bus:
        if self._loop is None:  # `async with await Bus.open(...)` enters a bus that is open already
            await self._start()
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self._close(kind, error, tb)

    @property
    def session(self) -> zenoh.Session:
        if self._session is None:
            raise BusError("the bus is not open (async with Bus(options), or await Bus.open(options))")
        return self._session

    @property
    def loop(self) -> asyncio.AbstractEventLoop:
        if self._loop is None:
            raise BusError("the bus is not open (async with Bus(options), or await Bus.open(options))")
        return self._loop

    @property
    def closed(self) -> bool:
        return self._closed

    # ----------------------------------------------------------------- publish

    def publish(self, key: str, message: Any, delivery: Delivery | None = None) -> None:
        """Encode and put; the congestion control is the key's delivery policy (or `delivery`)."""
        self.put_raw(key, encode(message), delivery)

    def put_raw(self, key: str, payload: bytes, delivery: Delivery | None = None) -> None:
        if self._closed:
            raise BusError(f"bus closed, cannot publish on {key}")
        publisher = self._publishers.get(key)
        if publisher is None:
            policy = delivery or delivery_of(key)
            publisher = self.session.declare_publisher(
                key,
                encoding=ENCODING,
                congestion_control=_CONGESTION[policy],
                allowed_destination=zenoh.Locality.REMOTE,
            )
            self._publishers[key] = publisher
            if policy is Delivery.FANOUT:
                self._fanned.add(key)
            elif in_turn(key):
                self._in_turn.add(key)
        fanout = self._fanout
        if key in self._fanned:
            self._fan_out(publisher, payload)
        elif fanout is None or key not in self._in_turn or not fanout.put_in_turn(publisher, payload):
            publisher.put(payload)  # at once: no events of this bus are queued ahead of it
        local = self._local.get(key)
        if local is None:
            target = zenoh.KeyExpr(key)
            local = self._local[key] = [
                s._local
                for s in self._subscriptions
                if s._local is not None and s._key_expr.intersects(target)
            ]
        for deliver in local:
            deliver(key, payload)

    def _fan_out(self, publisher: zenoh.Publisher, payload: bytes) -> None:
        if self._fanout is None:
            self._fanout = FanOut()
        self._fanout.put(publisher, payload)
        now = self.loop.time()
        if now - self._fanout_reported >= 1.0:
            self._fanout_reported = now
            self._fanout.report()

    # --------------------------------------------------------------- subscribe

    @overload
    def subscribe(
        self, key: str, kind: type[T], delivery: Delivery | None = None, capacity: int | None = None
    ) -> Subscription[T]: ...
    @overload
    def subscribe(
        self, key: str, kind: Any, delivery: Delivery | None = None, capacity: int | None = None
    ) -> Subscription[Any]: ...
    def subscribe(
        self, key: str, kind: Any, delivery: Delivery | None = None, capacity: int | None = None
    ) -> Subscription[Any]:
        """Decoded messages of `key` (a key expression); policy from the key unless given."""
        sent = delivery or delivery_of(key)
        policy = _received(sent)
        channel: Channel[Any] = Channel(self.loop, policy, capacity or _capacity(sent))
        sub: Subscription[Any] = Subscription(self, key, channel)

        def received(sample_key: str, payload: bytes, push: Callable[[Any], bool]) -> None:
            try:
                message = decode(payload, kind)
            except InvalidInput as error:
                sub.invalid += 1
                log.warning("refused message on %s: %s: %s", sample_key, error.field, error.rule)
                return
            push(message)

        def on_sample(sample: zenoh.Sample) -> None:
            received(str(sample.key_expr), sample.payload.to_bytes(), channel.push)

        sub._local = lambda sample_key, payload: received(sample_key, payload, channel.push_local)
        self._declare(sub, lambda cb: self.session.declare_subscriber(key, cb), on_sample)
        return sub

    def subscribe_raw(
        self, key: str, delivery: Delivery = Delivery.RELIABLE, capacity: int | None = None
    ) -> Subscription[Raw]:
        """Undecoded samples (key, bytes) of a key expression, e.g. `lejon/didi/**` to capture all;
        reliable by default, with FANOUT's capacity: a tap takes the events' bursts too."""
        size = capacity or (FANOUT_CAPACITY if delivery is Delivery.RELIABLE else _capacity(delivery))
        channel: Channel[Raw] = Channel(self.loop, _received(delivery), size)
        sub = Subscription(self, key, channel)

        def on_sample(sample: zenoh.Sample) -> None:
            channel.push(Raw(str(sample.key_expr), sample.payload.to_bytes(), str(sample.encoding)))

        sub._local = lambda sample_key, payload: channel.push_local(Raw(sample_key, payload))
        self._declare(sub, lambda cb: self.session.declare_subscriber(key, cb), on_sample)
        return sub

    def _declare(
        self,
        sub: Subscription[Any],
        declare: Callable[[zenoh.handlers.Callback[Any]], Any],
        on_item: Callable[[Any], None],
    ) -> None:
        if self._closed:
            raise BusError(f"bus closed, cannot declare {sub.key}")

        def guarded(item: Any) -> None:
            try:
                on_item(item)
            except Exception:  # a callback exception would only reach zenoh's logger
                log.exception("callback on %s failed", sub.key)

        sub._entity = declare(zenoh.handlers.Callback(guarded, sub._dropped_hook.set))
        self._subscriptions.append(sub)
        self._local.clear()  # the matches per key are found again

    async def _undeclare(self, sub: Subscription[Any]) -> None:
        if sub in self._subscriptions:
            self._subscriptions.remove(sub)
            self._local.clear()
        entity, sub._entity = sub._entity, None
        left = sub._channel.close()
        if entity is not None:
            with contextlib.suppress(zenoh.ZError):
                entity.undeclare()
            await asyncio.to_thread(sub._dropped_hook.wait, DROP_HOOK_TIMEOUT_S)
        for item in left:
            if isinstance(item, zenoh.Query):
                _finalise(item)

    # ------------------------------------------------------------------ query

    @overload
    async def query(self, key: str, request: Any, reply_type: type[R], *, timeout: float) -> R: ...
    @overload
    async def query(self, key: str, request: Any, reply_type: Any, *, timeout: float) -> Any: ...
    async def query(self, key: str, request: Any, reply_type: Any, *, timeout: float) -> Any:
        """The first reply to a query (request None: no payload); NoReply after `timeout` s."""
        raw = await self.query_raw(key, None if request is None else encode(request), timeout=timeout)
        return decode(raw, reply_type, "reply")

    async def query_raw(self, key: str, payload: bytes | None, *, timeout: float) -> bytes:
        if self._closed:
            raise BusError(f"bus closed, cannot query {key}")
        future: asyncio.Future[bytes] = self.loop.create_future()

        def settle(result: bytes | BaseException) -> None:
            if future.done():
                return
            if isinstance(result, BaseException):
                future.set_exception(result)
            else:
                future.set_result(result)

        def to_loop(result: bytes | BaseException) -> None:
            with contextlib.suppress(RuntimeError):
                if not self.loop.is_closed():
                    self.loop.call_soon_threadsafe(settle, result)

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                to_loop(reply.ok.payload.to_bytes())
            elif reply.err is not None:
                to_loop(ErrorReply(key, reply.err.payload.to_string()))

        def on_done() -> None:
            to_loop(NoReply(key, timeout))

        kwargs: dict[str, Any] = {"timeout": timeout, "congestion_control": zenoh.CongestionControl.BLOCK}
        if payload is not None:
            kwargs.update(payload=payload, encoding=ENCODING)
        self.session.get(key, zenoh.handlers.Callback(on_reply, on_done), **kwargs)
        try:
            async with asyncio.timeout(timeout + 1.0):  # zenoh's own timeout normally ends it first
                return await future
        except TimeoutError:
            raise NoReply(key, timeout) from None

    # ------------------------------------------------------------------ serve

    def serve(
        self,
        key: str,
        request_type: Any,
        handler: Callable[[Any], Any | Awaitable[Any]],
        on_invalid: Callable[[InvalidInput], Any],
        empty: Callable[[], Any] | None = None,
    ) -> Subscription[zenoh.Query]:
        """Answer queries on `key`: decode the payload as `request_type`, reply `handler(request)`;
        a request that does not decode is answered with `on_invalid(error)` (e.g. Rejected). With
        `empty`, a query without payload is handled as `empty()` (an optional payload)."""

        async def answer(query: zenoh.Query) -> Any:
            payload = b"" if query.payload is None else query.payload.to_bytes()
            try:
                request = empty() if empty is not None and not payload else decode(payload, request_type)
            except InvalidInput as error:
                log.info("refused request on %s: %s: %s", key, error.field, error.rule)
                return on_invalid(error)
            result = handler(request)
            return await result if isinstance(result, Awaitable) else result

        return self._queryable(key, answer)

    def serve_keyed(
        self,
        key: str,
        request_type: Any,
        handler: Callable[[str, Any], Any | Awaitable[Any]],
        on_invalid: Callable[[InvalidInput], Any],
    ) -> Subscription[zenoh.Query]:
        """As `serve`, for a key with a wildcard: `handler(query_key, request)`, e.g. the identity of
        `drive/submit/<client>` (the router's access control decides who may query which key)."""

        async def answer(query: zenoh.Query) -> Any:
            payload = b"" if query.payload is None else query.payload.to_bytes()
            try:
                request = decode(payload, request_type)
            except InvalidInput as error:
                log.info("refused request on %s: %s: %s", query.key_expr, error.field, error.rule)
                return on_invalid(error)
            result = handler(str(query.key_expr), request)
            return await result if isinstance(result, Awaitable) else result

        return self._queryable(key, answer)

    def serve_empty(self, key: str, handler: Callable[[], Any]) -> Subscription[zenoh.Query]:
        """Answer queries without payload (e.g. `drive/state`) with `handler()`."""

        async def answer(query: zenoh.Query) -> Any:
            return handler()

        return self._queryable(key, answer)

    def _queryable(
        self, key: str, answer: Callable[[zenoh.Query], Awaitable[Any]]
    ) -> Subscription[zenoh.Query]:
        channel: Channel[zenoh.Query] = Channel(self.loop, Delivery.RELIABLE, RELIABLE_CAPACITY)
        sub = Subscription(self, key, channel)

        def on_query(query: zenoh.Query) -> None:
            if not channel.push(query):
                _finalise(query)  # closing: let the caller know at once instead of at its timeout

        self._declare(sub, lambda cb: self.session.declare_queryable(key, cb), on_query)

        async def serve_loop() -> None:
            async for query in sub:
                try:
                    reply = await answer(query)
                    query.reply(query.key_expr, encode(reply), encoding=ENCODING)
                except Exception as error:
                    log.exception("handler of %s failed", key)
                    with contextlib.suppress(Exception):
                        query.reply_err(f"internal error: {type(error).__name__}: {error}".encode())
                finally:
                    _finalise(query)

        self.spawn(serve_loop(), f"serve {key}")
        return sub

    # --------------------------------------------------------------- liveliness

    def declare_token(self, key: str) -> zenoh.LivelinessToken:
        """A liveliness token that lives until the bus closes (or until `undeclare()`)."""
        token = self.session.liveliness().declare_token(key)
        self._tokens.append(token)
        return token

    def watch_alive(self, key: str) -> Subscription[PresenceChange]:
        """Appearances and disappearances of tokens under `key`, starting with those present."""
        channel: Channel[PresenceChange] = Channel(self.loop, Delivery.RELIABLE, RELIABLE_CAPACITY)
        sub = Subscription(self, key, channel)

        def on_sample(sample: zenoh.Sample) -> None:
            channel.push(PresenceChange(str(sample.key_expr), sample.kind == zenoh.SampleKind.PUT))

        self._declare(
            sub, lambda cb: self.session.liveliness().declare_subscriber(key, cb, history=True), on_sample
        )
        return sub

    async def alive(self, key: str, timeout: float = 1.0) -> set[str]:
        """The keys of the tokens present now under `key` (a liveliness query)."""
        found: set[str] = set()
        done = asyncio.Event()

        def on_reply(reply: zenoh.Reply) -> None:
            if reply.ok is not None:
                name = str(reply.ok.key_expr)
                with contextlib.suppress(RuntimeError):
                    self.loop.call_soon_threadsafe(found.add, name)

        def on_done() -> None:
            with contextlib.suppress(RuntimeError):
                self.loop.call_soon_threadsafe(done.set)

        self.session.liveliness().get(key, zenoh.handlers.Callback(on_reply, on_done), timeout=timeout)
        with contextlib.suppress(TimeoutError):
            async with asyncio.timeout(timeout + 1.0):
                await done.wait()
        return found

    # ------------------------------------------------------------------ tasks

    def handle(self, stream: Subscription[T], handler: Callable[[T], None], name: str) -> asyncio.Task[None]:
        """Call `handler` on the loop for each message of `stream`, in order; an exception is logged
        with the message and the loop goes on (no exception escapes a service loop)."""

        async def each() -> None:
            async for message in stream:
                try:
                    handler(message)
                except Exception:
                    log.exception("%s refused %r", name, message)

        return self.spawn(each(), name)

    def spawn(self, coroutine: Awaitable[None], name: str) -> asyncio.Task[None]:
        """A task of the bus's TaskGroup, cancelled on close. An exception in it is logged and, as
        in any TaskGroup, cancels the bus's other tasks and the task that opened the bus, and is
        raised where the bus closes. Once the group is shutting down (after a failure, or closed)
        a task is still started, loose, and cancelled on close."""

        async def guarded() -> None:
            try:
                await coroutine
            except asyncio.CancelledError:
                raise
            except Exception:
                log.exception("task %s failed", name)
                raise

        work = guarded()
        try:
            if self._group is None:
                raise RuntimeError("no task group")
            task = self._group.create_task(work, name=name)
        except RuntimeError:
            task = self.loop.create_task(work, name=name)
        self._tasks.add(task)

        def done(task: asyncio.Task[None]) -> None:
            self._tasks.discard(task)
            if inspect.iscoroutine(coroutine):  # a task cancelled before it began never ran it:
                coroutine.close()  # closed here, not left for the collector to warn of

        task.add_done_callback(done)
        return task

    # ------------------------------------------------------------------ close

    async def close(self) -> None:
        """Undeclare everything, wait for the drop hooks, finalise pending queries, close the
        session; then leave the TaskGroup, which raises what a task of the bus failed with."""
        await self._close(None, None, None)

    async def _close(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        if self._closed or self._session is None:
            return
        self._closed = True
        inside = asyncio.current_task() in self._tasks  # closed by a task of its own
        for token in self._tokens:
            with contextlib.suppress(zenoh.ZError):
                token.undeclare()  # type: ignore[no-untyped-call]
        self._tokens.clear()
        await asyncio.gather(*(self._undeclare(sub) for sub in list(self._subscriptions)))
        tasks = [t for t in self._tasks if t is not asyncio.current_task()]
        for task in tasks:
            task.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        if self._fanout is not None:  # the last events (a shutdown's cancelled) go out first
            await asyncio.to_thread(self._fanout.close, DROP_HOOK_TIMEOUT_S)
            self._fanout.report()
        for publisher in self._publishers.values():
            with contextlib.suppress(zenoh.ZError):
                publisher.undeclare()  # type: ignore[no-untyped-call]
        self._publishers.clear()
        await asyncio.to_thread(self.session.close)
        group, self._group = self._group, None
        if group is not None and not inside:  # a task cannot wait for itself to end
            # the block's own error stays as it is; a cancellation by the group (a task failed)
            # is taken back and the failure raised instead
            cancelled = kind is not None and issubclass(kind, asyncio.CancelledError)
            await group.__aexit__(*((kind, error, tb) if cancelled else (None, None, None)))


def _capacity(delivery: Delivery) -> int:
    """A FANOUT subscription holds a whole burst (a cleared queue's events): a full queue would
    hold up zenoh's delivery, and the sender's fan-out thread with it."""
    capacities = {
        Delivery.RELIABLE: RELIABLE_CAPACITY,
        Delivery.LATEST: LATEST_CAPACITY,
        Delivery.FANOUT: FANOUT_CAPACITY,
    }
    return capacities[delivery]


def _received(delivery: Delivery) -> Delivery:
    """The receiving queue's policy: FANOUT is dropped at the sender only, never on receipt."""
    return Delivery.RELIABLE if delivery is Delivery.FANOUT else delivery


def _finalise(query: zenoh.Query) -> None:
    with contextlib.suppress(Exception):
        query.drop()  # type: ignore[no-untyped-call]
