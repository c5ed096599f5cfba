"""The steerer on hardware's samples: late and irregular (it takes the interval from the samples'
own times, not the nominal time base), one dropped, one repeated, the ones after a stall."""

from __future__ import annotations

import asyncio
import socket
import time

import numpy as np
import pytest

from lejon_bus.bridge import Bus
from lejon_bus.figures import plan
from lejon_bus.keys import Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.figures import Translate
from schemas.rcx import MotorCommand, SensorSample
from schemas.steer import SteerMove, SteerSetup
from services.steerer.core import SteererCore
from services.steerer.service import SteererService

NXT = load_profile("nxt")
TICKS = 40
"""Ticks a wheel counts per 50 ms time base in these runs: about 80 % of full speed."""


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


def cruising(steps: int = 12) -> tuple[SteererCore, SensorSample]:
    """A TRANSLATE of 300 cm under way at TICKS per time base, on time: (the core, the last sample)."""
    core = SteererCore(NXT)
    core.setup("c", 0, plan(Translate(300.0), NXT))
    core.move()
    sample = SensorSample(0, 0.0, 0, 0, 1)
    for k in range(1, steps + 1):
        core.on_sample(sample)
        sample = SensorSample(k, 50.0 * k, TICKS * k, TICKS * k, 1)
    core.on_sample(sample)
    return core, sample


def observed(core: SteererCore) -> np.ndarray:
    return np.asarray(core._engine.lejon.speed[0]).copy()


@pytest.mark.parametrize("late_ms", [100.0, 75.0, 30.0])
def test_an_irregular_interval_is_observed_at_its_real_length(late_ms: float) -> None:
    """A dropped sample (100 ms), a late read (75 ms), an early one (30 ms): the counts over the
    interval are the same speed, and the observer sees the same speed per time base."""
    core, last = cruising()
    before = observed(core)
    assert np.allclose(before, TICKS, atol=1.0)
    ticks = round(TICKS * late_ms / 50.0)
    core.on_sample(
        SensorSample(
            last.seq + 1, last.time_ms + late_ms, last.ticks_left + ticks, last.ticks_right + ticks, 1
        )
    )
    assert np.allclose(observed(core), before, atol=0.6), (observed(core), before)


def test_without_the_samples_times_a_dropped_sample_looks_twice_as_fast() -> None:
    """What the real interval is for: the same counts stamped one time base apart (as the nominal
    time base would have it) read as a speed far above the wheel's."""
    core, last = cruising()
    core.on_sample(
        SensorSample(
            last.seq + 1, last.time_ms + 50.0, last.ticks_left + 2 * TICKS, last.ticks_right + 2 * TICKS, 1
        )
    )
    assert (observed(core) > 1.2 * TICKS).all()


def test_a_dropped_sample_leaves_the_odometry_whole() -> None:
    core, last = cruising()
    after = core.on_sample(
        SensorSample(last.seq + 2, last.time_ms + 100.0, last.ticks_left + 80, last.ticks_right + 80, 1)
    )
    assert after.odometry is not None
    assert after.odometry.ticks.left == last.ticks_left + 80  # every tick counted across the gap


@pytest.mark.asyncio
async def test_a_repeated_sample_over_the_bus_gets_the_same_answer_and_steps_nothing() -> None:
    endpoint = free_endpoint()
    keys = Keys("timing")
    daemon = await Bus.open(BusOptions.for_daemon(listen=(endpoint,)))
    client = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    try:
        steerer = SteererService(daemon, keys, NXT)
        steerer.start()
        answers = client.subscribe(keys.motors, MotorCommand)
        await asyncio.sleep(0.2)
        steerer.core.setup("c", 0, plan(Translate(300.0), NXT))
        steerer.core.move()
        for k in range(6):
            client.publish(keys.sensors, SensorSample(k, 50.0 * k, TICKS * k, TICKS * k, 1))
            assert (await answers.get(3.0)).seq == k
        travel = steerer.core._engine.travel.copy()
        client.publish(keys.sensors, SensorSample(5, 250.0, 5 * TICKS, 5 * TICKS, 1))  # the same again
        first = await answers.get(3.0)
        assert first == steerer.answer and first.seq == 5
        assert (steerer.core._engine.travel == travel).all()  # the core did not step
        client.publish(keys.sensors, SensorSample(3, 150.0, 3 * TICKS, 3 * TICKS, 1))  # an old one
        client.publish(keys.sensors, SensorSample(7, 350.0, 7 * TICKS, 7 * TICKS, 1))  # 6 dropped
        assert (await answers.get(3.0)).seq == 7  # the old one got no answer
    finally:
        await client.close()
        await daemon.close()


@pytest.mark.asyncio
async def test_a_steerer_that_stalled_answers_the_samples_its_rcx_went_on_to() -> None:
    """The host stalls 0.4 s (8 time bases) as sample 6 comes: the steerer takes it at the stall's
    end, and the RCX, whose clock went on and skipped the time bases it missed, sends 23 a moment
    later, 17 ahead. 23 is answered: the stream's clock, that of its samples on time, says it is
    due (by the late take of 6 it would be 16 time bases early, and every sample after it too)."""
    endpoint = free_endpoint()
    keys = Keys("stall")
    daemon = await Bus.open(BusOptions.for_daemon(listen=(endpoint,)))
    client = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    try:
        steerer = SteererService(daemon, keys, NXT)
        steerer.start()
        answers = client.subscribe(keys.motors, MotorCommand)
        await asyncio.sleep(0.2)
        steerer.core.setup("c", 0, plan(Translate(300.0), NXT))
        steerer.core.move()
        for k in range(6):
            client.publish(keys.sensors, SensorSample(k, 50.0 * k, TICKS * k, TICKS * k, 1))
            assert (await answers.get(3.0)).seq == k
        client.publish(keys.sensors, SensorSample(6, 300.0, 6 * TICKS, 6 * TICKS, 1))
        time.sleep(0.4)  # the stall itself: the loop (the steerer's) is held
        client.publish(keys.sensors, SensorSample(23, 1150.0, 23 * TICKS, 23 * TICKS, 1))
        assert (await answers.get(3.0)).seq == 6
        assert (await answers.get(3.0)).seq == 23
        assert steerer.gate.refused == 0
    finally:
        await client.close()
        await daemon.close()


@pytest.mark.asyncio
async def test_a_figure_moved_after_a_stall_starts_on_the_newest_sample_not_on_those_waiting() -> None:
    """The host stalls after the figure's set-up while the RCX goes on sending, the robot standing:
    20 samples wait when the move is taken. The figure starts on the newest of them; stepped on the
    others it would read 20 time bases of still wheels, and the drive-model's stall watch fails a
    figure after 10 (NXT: 1 s)."""
    endpoint = free_endpoint()
    keys = Keys("backlog")
    daemon = await Bus.open(BusOptions.for_daemon(listen=(endpoint,)))
    client = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
    try:
        steerer = SteererService(daemon, keys, NXT)
        steerer.start()
        answers = client.subscribe(keys.motors, MotorCommand)
        await asyncio.sleep(0.2)
        for k in range(3):
            client.publish(keys.sensors, SensorSample(k, 50.0 * k, 100, 100, 1))
            assert (await answers.get(3.0)).seq == k
        steerer._on_command(SteerSetup("c", 0, plan(Translate(300.0), NXT)))
        waiting = steerer._samples
        assert waiting is not None
        for k in range(3, 23):  # the stall: the loop is held while the samples come, one a time base
            time.sleep(0.05)
            client.publish(keys.sensors, SensorSample(k, 50.0 * k, 100, 100, 1))
        deadline = time.monotonic() + 3.0
        while waiting.pending() < 20 and time.monotonic() < deadline:
            time.sleep(0.01)
        assert waiting.pending() == 20
        steerer._on_command(SteerMove("c", 0))  # taken as the stall ends, before the samples
        while (answer := await answers.get(3.0)).idle:
            pass
        assert answer.seq == 22 and steerer.held is not None and steerer.held.seq == 22
        assert answer.motors[0].mode == "forward"
        await asyncio.sleep(0.2)  # the samples' handler: nothing waits for it any more
        assert int(steerer.core._engine.time_base[0]) == 0
    finally:
        await client.close()
        await daemon.close()
