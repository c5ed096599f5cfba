"""The asyncio bridge over real zenoh sessions on loopback (a daemon-role peer and a client)."""

from __future__ import annotations

import asyncio
import logging
import threading
import time

import pytest

from lejon_bus.bridge import Bus, ErrorReply, NoReply, PresenceChange
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Delivery, Keys
from lejon_bus.session import BusOptions
from schemas.common import Pose
from schemas.drive import Accepted, DriveState, Rejected, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import SensorSample

K = Keys("bustest")


async def wait_matched(sub_bus: Bus, pub_bus: Bus, key: str, kind: type) -> None:
    """Publish probes until the subscriber side has its route (declarations propagate async)."""
    probe = sub_bus.subscribe_raw(key)
    try:
        for _ in range(200):
            pub_bus.put_raw(key, b"null")
            try:
                await probe.get(timeout=0.05)
                return
            except TimeoutError:
                continue
        raise AssertionError(f"no route to {key}")
    finally:
        await probe.close()


@pytest.mark.asyncio
async def test_publish_subscribe_across_sessions_with_json_encoding(daemon_bus: Bus, client_bus: Bus) -> None:
    raw = client_bus.subscribe_raw(K.sensors)
    typed = client_bus.subscribe(K.sensors, SensorSample)
    await wait_matched(client_bus, daemon_bus, K.sensors, SensorSample)
    while raw.get_nowait() is not None:
        pass
    sample = SensorSample(seq=7, time_ms=700.0, ticks_left=-12, ticks_right=13)
    daemon_bus.publish(K.sensors, sample)
    got = await raw.get(timeout=5)
    while got.payload == b"null":  # a late probe of wait_matched (it overtook no sample: FIFO)
        got = await raw.get(timeout=5)
    assert got.encoding == "application/json"
    assert got.payload == b'{"seq":7,"time_ms":700.0,"ticks_left":-12,"ticks_right":13}'
    assert await typed.get(timeout=5) == sample
    assert typed.invalid >= 1  # the b"null" probes were refused, not delivered


@pytest.mark.asyncio
async def test_invalid_messages_are_logged_and_skipped(
    daemon_bus: Bus, client_bus: Bus, caplog: pytest.LogCaptureFixture
) -> None:
    sub = client_bus.subscribe(K.sensors, SensorSample)
    await wait_matched(client_bus, daemon_bus, K.sensors, SensorSample)
    invalid_before = sub.invalid
    while sub.get_nowait() is not None:
        pass
    daemon_bus.put_raw(K.sensors, b'{"seq":-1,"time_ms":0,"ticks_left":0,"ticks_right":0}')
    daemon_bus.put_raw(K.sensors, b"garbage")
    daemon_bus.publish(K.sensors, SensorSample(seq=1, time_ms=0.0, ticks_left=0, ticks_right=0))
    assert (await sub.get(timeout=5)).seq == 1
    assert sub.invalid == invalid_before + 2
    assert "refused message on lejon/bustest/rcx/sensors: seq: Expected `int` >= 0" in caplog.text


def _submit(request: SubmitPath) -> SubmitReply:
    return Accepted(
        command_id=request.command_id or "auto-1", queue_position=0, figure_count=len(request.figures)
    )


@pytest.mark.asyncio
async def test_query_and_serve(daemon_bus: Bus, client_bus: Bus) -> None:
    daemon_bus.serve(K.submit, SubmitPath, _submit, lambda e: Rejected(e.field, e.rule))
    request = SubmitPath([Translate(10.0), Translate(-5.0)], command_id="q1")
    reply = await _retry_query(client_bus, K.submit, request, SubmitReply)
    assert reply == Accepted(command_id="q1", queue_position=0, figure_count=2)
    raw = await client_bus.query_raw(K.submit, b'{"figures":[{"type":"rotate","angle_deg":0}]}', timeout=5)
    assert raw == b'{"type":"rejected","field":"figures[0].angle_deg","rule":"must not be zero"}'


async def _retry_query(bus: Bus, key: str, request: object, reply_type: object) -> object:
    """The first query may race the queryable's declaration; retry a few times on NoReply."""
    for _ in range(50):
        try:
            return await bus.query(key, request, reply_type, timeout=0.5)
        except NoReply:
            continue
    raise AssertionError(f"no queryable on {key}")


@pytest.mark.asyncio
async def test_serve_empty_and_async_handlers_keep_order(daemon_bus: Bus, client_bus: Bus) -> None:
    served: list[int] = []

    async def slow(request: SubmitPath) -> SubmitReply:
        n = len(served)
        served.append(n)
        await asyncio.sleep(0.01 if n % 2 else 0)  # interleaving would reorder if handled concurrently
        return Accepted(command_id=f"c{n}", queue_position=n, figure_count=1)

    daemon_bus.serve(K.submit, SubmitPath, slow, lambda e: Rejected(e.field, e.rule))
    state = DriveState("IDLE", None, [], Pose(), Pose())
    daemon_bus.serve_empty(K.state, lambda: state)
    assert await _retry_query(client_bus, K.state, None, DriveState) == state
    await _retry_query(client_bus, K.submit, SubmitPath([Translate(1.0)]), SubmitReply)
    replies = await asyncio.gather(
        *(client_bus.query(K.submit, SubmitPath([Translate(1.0)]), SubmitReply, timeout=5) for _ in range(10))
    )
    positions = sorted(r.queue_position for r in replies)
    assert positions == list(range(1, 11))
    assert served == list(range(11))


@pytest.mark.asyncio
async def test_handler_exception_gives_an_error_reply_and_the_queryable_goes_on(
    daemon_bus: Bus, client_bus: Bus
) -> None:
    calls = 0

    def flaky(request: SubmitPath) -> SubmitReply:
        nonlocal calls
        calls += 1
        if calls == 1:
            raise RuntimeError("boom")
        return _submit(request)

    daemon_bus.serve(K.submit, SubmitPath, flaky, lambda e: Rejected(e.field, e.rule))
    for _ in range(50):
        try:
            await client_bus.query(K.submit, SubmitPath([Translate(1.0)]), SubmitReply, timeout=0.5)
        except ErrorReply as error:
            assert "RuntimeError: boom" in error.message
            break
        except NoReply:
            continue
    else:
        raise AssertionError("no error reply")
    ok = await client_bus.query(
        K.submit, SubmitPath([Translate(1.0)], command_id="z"), SubmitReply, timeout=5
    )
    assert ok == Accepted(command_id="z", queue_position=0, figure_count=1)


@pytest.mark.asyncio
async def test_query_without_queryable_times_out(client_bus: Bus) -> None:
    started = time.monotonic()
    with pytest.raises(NoReply) as info:
        await client_bus.query(K.control, None, SubmitReply, timeout=0.3)
    assert info.value.key == K.control
    assert time.monotonic() - started < 2.0


@pytest.mark.asyncio
async def test_bad_reply_is_invalid_input_named_reply(daemon_bus: Bus, client_bus: Bus) -> None:
    daemon_bus.serve_empty(K.state, lambda: Rejected("x", "y"))
    with pytest.raises(InvalidInput) as info:
        await _retry_query(client_bus, K.state, None, DriveState)
    assert info.value.field.startswith("reply")


@pytest.mark.asyncio
async def test_liveliness_tokens_and_watcher(daemon_bus: Bus, endpoint: str) -> None:
    watch = daemon_bus.watch_alive(K.alive_all)
    daemon_bus.declare_token(K.alive("drive-model"))
    assert await watch.get(timeout=5) == PresenceChange(K.alive("drive-model"), True)
    other = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    other.declare_token(K.alive("steerer"))
    assert await watch.get(timeout=5) == PresenceChange(K.alive("steerer"), True)
    assert await daemon_bus.alive(K.alive_all, timeout=1) == {K.alive("drive-model"), K.alive("steerer")}
    await other.close()
    assert await watch.get(timeout=5) == PresenceChange(K.alive("steerer"), False)
    late = daemon_bus.watch_alive(K.alive_all)  # history: a late watcher sees who is there
    assert await late.get(timeout=5) == PresenceChange(K.alive("drive-model"), True)


@pytest.mark.asyncio
async def test_latest_drops_the_oldest_when_the_reader_is_slow(daemon_bus: Bus, client_bus: Bus) -> None:
    sub = client_bus.subscribe(K.truth, SensorSample, delivery=Delivery.LATEST, capacity=8)
    await wait_matched(client_bus, daemon_bus, K.truth, SensorSample)
    reliable = client_bus.subscribe(K.rcx_event, SensorSample)  # a marker after the burst
    await wait_matched(client_bus, daemon_bus, K.rcx_event, SensorSample)
    for seq in range(100):
        daemon_bus.publish(K.truth, SensorSample(seq=seq, time_ms=0.0, ticks_left=0, ticks_right=0))
    daemon_bus.publish(K.rcx_event, SensorSample(seq=100, time_ms=0.0, ticks_left=0, ticks_right=0))
    await reliable.get(timeout=5)
    async with asyncio.timeout(5):  # the truth subscriber's thread may still be pushing its last ones
        while sub.pending() + sub.dropped < 100:
            await asyncio.sleep(0)
    got = []
    while (msg := sub.get_nowait()) is not None:
        got.append(msg.seq)
    assert len(got) == 8
    assert got == sorted(got)
    assert got[-1] == 99
    assert sub.dropped == 100 - 8  # on loopback zenoh delivers all 100; the queue dropped the oldest


@pytest.mark.asyncio
async def test_reliable_never_drops_under_backpressure(daemon_bus: Bus, client_bus: Bus) -> None:
    """20 000 messages into a queue of 16 with a reader that yields: all arrive, in order."""
    sub = client_bus.subscribe(K.motors, SensorSample, capacity=16)
    await wait_matched(client_bus, daemon_bus, K.motors, SensorSample)
    while sub.get_nowait() is not None:
        pass
    n = 20_000

    async def produce() -> None:
        for seq in range(n):
            daemon_bus.publish(K.motors, SensorSample(seq=seq, time_ms=0.0, ticks_left=0, ticks_right=0))
            if seq % 1000 == 0:
                await asyncio.sleep(0)

    producer = asyncio.create_task(produce())
    seqs: list[int] = []
    async with asyncio.timeout(60):
        while len(seqs) < n:
            seqs.append((await sub.get(timeout=10)).seq)
            if len(seqs) % 97 == 0:
                await asyncio.sleep(0)
    await producer
    assert seqs == list(range(n))
    assert sub.dropped == 0


@pytest.mark.asyncio
async def test_close_ends_iterators_and_finalises_queued_queries(endpoint: str) -> None:
    server = await Bus.open(BusOptions.for_daemon(listen=(endpoint,)))
    client = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    gate, held = asyncio.Event(), asyncio.Event()

    async def blocked(request: SubmitPath) -> SubmitReply:
        if request.command_id == "probe":  # answered at once: the route is there
            return _submit(request)
        held.set()  # the first is held; the server answers in order, so the others queue behind it
        await gate.wait()
        return _submit(request)

    server.serve(K.submit, SubmitPath, blocked, lambda e: Rejected(e.field, e.rule))
    sub = server.subscribe(K.sensors, SensorSample)
    ended = asyncio.create_task(_drain(sub))
    await _retry_query(client, K.submit, SubmitPath([Translate(1.0)], "probe"), SubmitReply)
    queries = [
        asyncio.create_task(client.query(K.submit, SubmitPath([Translate(1.0)]), SubmitReply, timeout=10))
        for _ in range(3)
    ]
    await asyncio.wait_for(held.wait(), 5)
    started = time.monotonic()
    await server.close()
    results = await asyncio.gather(*queries, return_exceptions=True)
    assert time.monotonic() - started < 5  # not the queries' 10 s timeout
    assert all(isinstance(r, NoReply) for r in results), results
    assert await asyncio.wait_for(ended, 2) == 0
    await client.close()


async def _drain(sub: object) -> int:
    count = 0
    async for _ in sub:  # type: ignore[attr-defined]
        count += 1
    return count


def test_no_callback_reaches_a_closed_loop(endpoint: str, caplog: pytest.LogCaptureFixture) -> None:
    """A loop that closes without closing its bus: the other side keeps publishing, nothing breaks."""
    caplog.set_level(logging.DEBUG)
    publisher_ready = threading.Event()
    stop = threading.Event()
    published_after_close = threading.Event()
    sent = [0]
    closed_at: list[int] = []  # how many were sent when the loop was closed

    def publish_forever() -> None:
        async def run() -> None:
            bus = await Bus.open(BusOptions.for_daemon(listen=(endpoint,)))
            publisher_ready.set()
            seq = 0
            while not stop.is_set() and seq < 20_000:  # bounded: stops by itself if the test fails
                bus.publish(K.motors, SensorSample(seq=seq, time_ms=0.0, ticks_left=0, ticks_right=0))
                seq += 1
                sent[0] = seq
                if closed_at and seq >= closed_at[0] + 200:  # 200 more sent to the closed loop's session
                    published_after_close.set()
                await asyncio.sleep(0.001)
            await bus.close()

        asyncio.run(run())

    thread = threading.Thread(target=publish_forever)
    thread.start()
    assert publisher_ready.wait(10)
    loop = asyncio.new_event_loop()
    bus: Bus = loop.run_until_complete(Bus.open(BusOptions.for_client(connect=(endpoint,))))
    sub = bus.subscribe(K.motors, SensorSample)
    got = loop.run_until_complete(sub.get(timeout=5))
    assert got.seq >= 0
    loop.close()  # closed with the subscription still declared
    closed_at.append(sent[0])
    assert published_after_close.wait(10)
    stop.set()
    thread.join(10)
    bus.session.close()  # type: ignore[no-untyped-call]
    assert "Traceback" not in caplog.text


# A publication of a bus reaches its own subscriptions on the loop, once, and other sessions via zenoh.
L = Keys("localtest")


def sample(seq: int) -> SensorSample:
    return SensorSample(seq=seq, time_ms=0.0, ticks_left=seq, ticks_right=-seq)


@pytest.mark.asyncio
async def test_that_a_publication_reaches_its_own_bus_once_and_the_other_session_too(
    daemon_bus: Bus, client_bus: Bus
) -> None:
    remote = client_bus.subscribe(L.sensors, SensorSample)
    await wait_matched(client_bus, daemon_bus, L.sensors, SensorSample)
    while remote.get_nowait() is not None:
        pass
    typed = daemon_bus.subscribe(L.sensors, SensorSample)
    tap = daemon_bus.subscribe_raw(L.all)
    daemon_bus.publish(L.sensors, sample(1))
    daemon_bus.publish(L.sensors, sample(2))
    assert typed.get_nowait() == sample(1)  # delivered before publish returned: no thread hop
    assert typed.get_nowait() == sample(2)
    assert [(r.key, r.payload) for r in (tap.get_nowait(), tap.get_nowait())] == [
        (L.sensors, b'{"seq":1,"time_ms":0.0,"ticks_left":1,"ticks_right":-1}'),
        (L.sensors, b'{"seq":2,"time_ms":0.0,"ticks_left":2,"ticks_right":-2}'),
    ]
    assert [(await remote.get(5.0)).seq, (await remote.get(5.0)).seq] == [1, 2]
    await typed.close()
    daemon_bus.publish(L.sensors, sample(3))
    assert typed.get_nowait() is None and typed.pending() == 0  # closed: no longer delivered
    assert tap.get_nowait() is not None and tap.get_nowait() is None  # exactly once each
    assert (await remote.get(5.0)).seq == 3


@pytest.mark.asyncio
async def test_that_a_full_reliable_queue_of_its_own_bus_takes_everything_without_blocking(
    daemon_bus: Bus,
) -> None:
    sub = daemon_bus.subscribe(L.motors, SensorSample, capacity=4)
    for seq in range(10):
        daemon_bus.publish(L.motors, sample(seq))  # would block the loop forever if it waited
    assert [(await sub.get(1.0)).seq for _ in range(10)] == list(range(10))
    for seq in range(10, 14):  # the overdraft is paid off: the capacity is the same again
        daemon_bus.publish(L.motors, sample(seq))
    assert [(await sub.get(1.0)).seq for _ in range(4)] == [10, 11, 12, 13]
    assert sub.dropped == 0
