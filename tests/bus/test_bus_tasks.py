"""The bus façade over a real zenoh session on loopback: `async with Bus(options)` owns a TaskGroup
of the tasks it spawns (a failure propagates, as in anyio and aiomqtt), subscriptions close
themselves on leaving their block, and `lejon_bus` exports its public API."""

from __future__ import annotations

import asyncio
import gc
import warnings

import pytest

import lejon_bus
from lejon_bus import Bus, BusError, BusOptions, Keys
from lejon_bus.net import free_endpoint
from schemas.rcx import SensorSample

K = Keys("tasks")


class ServiceDied(RuntimeError):
    pass


def daemon_options() -> BusOptions:
    return BusOptions.for_daemon(listen=(free_endpoint(),))


@pytest.mark.asyncio
async def test_a_failing_task_cancels_the_opener_and_is_raised_where_the_bus_closes() -> None:
    reached_the_end = False
    other_cancelled = asyncio.Event()

    async def dies() -> None:
        await asyncio.sleep(0)
        raise ServiceDied("lost the clock")

    async def serves() -> None:
        try:
            await asyncio.Event().wait()
        except asyncio.CancelledError:
            other_cancelled.set()
            raise

    with pytest.raises(ExceptionGroup) as caught:
        async with asyncio.timeout(10), Bus(daemon_options()) as bus:
            bus.spawn(serves(), "serves")
            bus.spawn(dies(), "dies")
            await asyncio.sleep(5)  # cancelled by the failure, long before
            reached_the_end = True
    assert caught.group_contains(ServiceDied, match="lost the clock")  # type: ignore[attr-defined]
    assert other_cancelled.is_set() and not reached_the_end
    assert bus.closed


@pytest.mark.asyncio
async def test_without_a_failure_leaving_the_block_cancels_the_tasks_and_raises_nothing() -> None:
    started = asyncio.Event()

    async def forever() -> None:
        started.set()
        await asyncio.Event().wait()

    async with Bus(daemon_options()) as bus:
        task = bus.spawn(forever(), "forever")
        await asyncio.wait_for(started.wait(), 5)
    assert task.cancelled() and bus.closed


@pytest.mark.asyncio
async def test_the_block_s_own_error_comes_out_as_it_is() -> None:
    with pytest.raises(KeyError):
        async with Bus(daemon_options()):
            raise KeyError("mine")


@pytest.mark.asyncio
async def test_open_and_close_without_a_block_raise_the_failure_at_close() -> None:
    bus = await Bus.open(daemon_options())
    failed = asyncio.Event()

    async def dies() -> None:
        failed.set()
        raise ServiceDied("gone")

    bus.spawn(dies(), "dies")
    with pytest.raises(asyncio.CancelledError):  # the opener (this task) is cancelled by the group
        await asyncio.wait_for(asyncio.Event().wait(), 5)
    assert failed.is_set()
    asyncio.current_task().uncancel()  # type: ignore[union-attr]
    with pytest.raises(ExceptionGroup) as caught:
        await bus.close()
    assert caught.group_contains(ServiceDied)  # type: ignore[attr-defined]


@pytest.mark.asyncio
async def test_a_bus_opened_without_a_block_can_still_be_entered_once() -> None:
    async with await Bus.open(daemon_options()) as bus:
        assert not bus.closed
    assert bus.closed
    with pytest.raises(BusError, match="open already"):
        await bus._start()


@pytest.mark.asyncio
async def test_a_bus_that_is_not_open_says_so() -> None:
    bus = Bus(daemon_options())
    with pytest.raises(BusError, match="not open"):
        bus.subscribe(K.motors, SensorSample)


@pytest.mark.asyncio
async def test_a_subscription_closes_itself_when_its_block_ends() -> None:
    async with Bus(daemon_options()) as bus:
        async with bus.subscribe(K.motors, SensorSample) as samples:
            bus.publish(K.motors, SensorSample(seq=1, time_ms=0.0, ticks_left=0, ticks_right=0))
            assert (await samples.get(timeout=5)).seq == 1
        bus.publish(K.motors, SensorSample(seq=2, time_ms=0.0, ticks_left=0, ticks_right=0))
        assert samples.get_nowait() is None  # closed: nothing more reaches it
        assert [item async for item in samples] == []


def test_that_lejon_bus_exports_its_public_api() -> None:
    assert sorted(lejon_bus.__all__) == sorted(set(lejon_bus._HOMES))  # each name once, each with a home
    for name in lejon_bus.__all__:
        value = getattr(lejon_bus, name)
        module = __import__(f"lejon_bus.{lejon_bus._HOMES[name]}", fromlist=[name])
        assert value is getattr(module, name), name
    assert {"Bus", "LejonClient", "BusOptions", "Keys", "InvalidInput", "Subscription"} <= set(
        lejon_bus.__all__
    )
    with pytest.raises(AttributeError, match="no attribute 'Nothing'"):
        _ = lejon_bus.Nothing  # type: ignore[attr-defined]


@pytest.mark.asyncio
async def test_a_task_cancelled_before_it_began_leaves_no_coroutine_unawaited() -> None:
    async def never_begun() -> None:
        raise AssertionError("it ran")

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        async with Bus(daemon_options()) as bus:
            bus.spawn(never_begun(), "late").cancel()  # as a closing bus cancels a task just spawned
        gc.collect()
    assert [str(w.message) for w in caught if "never awaited" in str(w.message)] == []
