"""The bridge contract (services/hardware/contract.py), point by point, over zenoh, for every bridge
in `conftest.BRIDGES`: the simulated RCX, the NXT over nxt-python's socket and devfile backends
against the fake brick, and whatever is added there."""

from __future__ import annotations

import asyncio
import itertools
import statistics
from typing import Any

import msgspec
import pytest

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.profile import Ports
from schemas.rcx import MotorOutput, SensorSample


def full(rig: Any) -> MotorOutput:
    return MotorOutput("forward", rig.profile.power_max)


STOP = MotorOutput("stop")
FLOAT = MotorOutput("float")


async def drive(rig: Any, samples: int, left: MotorOutput, right: MotorOutput) -> SensorSample:
    """Answer `samples` samples with the same outputs, as a steerer would; the last sample."""
    sample = await rig.fresh()
    for _ in range(samples):
        rig.command(sample.seq, left, right)
        sample = await rig.sample()
    return sample


async def settle(
    rig: Any, left: MotorOutput, right: MotorOutput, samples: int = 8, after: SensorSample | None = None
) -> tuple[SensorSample, SensorSample]:
    """Answer with `left`/`right` until the counts have stood still for three samples: (the first
    sample answered so, the last); from `after` (the sample a drive left unanswered) or a fresh one."""
    sample = first = after or await rig.fresh()
    still = 0
    for _ in range(40):
        rig.command(sample.seq, left, right)
        following = await rig.sample()
        moved = (following.ticks_left, following.ticks_right) != (sample.ticks_left, sample.ticks_right)
        still = 0 if moved else still + 1
        sample = following
        if still >= 3 and samples <= 0:
            return first, sample
        samples -= 1
    raise AssertionError("the wheels never came to rest")


@pytest.mark.asyncio
async def test_one_sample_per_time_base_with_seq_epoch_and_read_times(kind: Any, bridge: Any) -> None:
    async with bridge(kind) as rig:
        assert f"{rig.keys.root}/alive/{kind.token}" in await rig.alive()
        samples = [await rig.sample() for _ in range(30)]
        base = rig.profile.time_base_ms
        seqs = [s.seq for s in samples]
        assert seqs == list(range(seqs[0], seqs[0] + 30))  # nothing dropped, nothing repeated
        assert len({s.epoch for s in samples}) == 1 and samples[0].epoch > 0
        intervals = [b.time_ms - a.time_ms for a, b in itertools.pairwise(samples)]
        assert abs(statistics.median(intervals) - base) < 0.1 * base  # cadence
        # jitter: five in six intervals within 0.6 of a time base (a loaded host takes a sample
        # late now and then: one interval long, the next short), none as long as three
        off = [i for i in intervals if abs(i - base) >= 0.6 * base]
        assert len(off) <= len(intervals) // 6 and all(0 <= i < 3 * base for i in intervals), intervals
        if kind.token == "rcx":  # a bridge says when it read the counts and how old they were:
            # under a time base at the median, never as old as the device's silence (5 time bases)
            ages = [s.age_ms for s in samples]
            assert all(s.read_at_ms > 1e12 for s in samples) and min(ages) > 0
            assert statistics.median(ages) < base and max(ages) < 5 * base, ages


@pytest.mark.asyncio
async def test_a_restart_is_a_new_epoch(kind: Any, bridge: Any) -> None:
    async with bridge(kind, seed=1) as first:
        before = await first.sample()
    async with bridge(kind, seed=1) as second:
        after = await second.sample()
    assert after.epoch != before.epoch and after.epoch > 0
    assert after.seq < before.seq + 5  # its seq started again


@pytest.mark.asyncio
async def test_stop_after_is_honoured_by_the_device(kind: Any, bridge: Any) -> None:
    """One command, answered to nothing else: each wheel stops by itself after its ticks."""
    # its own stop, not its deadman, nor a Build HAT's pulse running out before a loaded bridge
    # renews it (that stop has its own test)
    async with bridge(kind, deadman_time_bases=6, pulse_s=0.5) as rig:
        _, start = await settle(rig, STOP, STOP, samples=0)
        most = rig.profile.max_ticks_per_time_base
        limit = WheelPair(most, 2 * most)
        rig.command(start.seq, full(rig), full(rig), stop_after=limit)
        for _ in range(5):  # unanswered (the deadman waits 6): long past both stops
            end = await rig.sample()
        left, right = abs(end.ticks_left - start.ticks_left), abs(end.ticks_right - start.ticks_right)
        tolerance = kind.stop_after_ticks
        assert abs(left - limit.left) <= tolerance, (left, limit.left)
        assert abs(right - limit.right) <= tolerance, (right, limit.right)


@pytest.mark.asyncio
async def test_brake_stops_shorter_than_float(kind: Any, bridge: Any) -> None:
    async with bridge(kind) as rig:
        coasted = {}
        for mode in ("stop", "float"):
            driving = await drive(rig, 10, full(rig), full(rig))  # answered on, so no deadman brakes
            running, end = await settle(rig, MotorOutput(mode), MotorOutput(mode), after=driving)  # type: ignore[arg-type]
            coasted[mode] = abs(end.ticks_left - running.ticks_left)
        assert coasted["float"] > 2 * coasted["stop"], coasted


@pytest.mark.asyncio
async def test_the_deadman_brakes_when_commands_stop(kind: Any, bridge: Any) -> None:
    async with bridge(kind) as rig:
        last = await drive(rig, 6, full(rig), full(rig))
        event = await rig.event("deadman", timeout=5.0)
        assert last.seq <= event.seq <= last.seq + kind.deadman_time_bases + 2  # `last` went unanswered
        after = [await rig.sample()]
        while after[-1].seq < event.seq + 4:
            after.append(await rig.sample())
        assert abs(after[-1].ticks_left - after[-3].ticks_left) <= 1  # standing (the gear's play), braked
        coast = abs(after[-1].ticks_left - last.ticks_left)
        assert coast < 10 * rig.profile.max_ticks_per_time_base  # not driven on


@pytest.mark.asyncio
async def test_counts_run_on_past_the_counters_wrap(kind: Any, bridge: Any) -> None:
    if not kind.wraps:
        pytest.skip(f"{kind.id}: its counter does not wrap")
    profile = load_profile(kind.profile)
    top = profile.counter_max
    async with bridge(kind, rotation_start=top - 60) as rig:
        start = await rig.sample()
        counts = [start.ticks_left]
        sample = start
        for _ in range(8):
            rig.command(sample.seq, full(rig), full(rig))
            sample = await rig.sample()
            counts.append(sample.ticks_left)
        steps = [b - a for a, b in itertools.pairwise(counts)]
        assert counts[-1] > top  # past the wrap, on the same line
        assert all(0 <= step <= 2 * profile.max_ticks_per_time_base for step in steps), steps


@pytest.mark.asyncio
async def test_ports_that_do_not_fit_the_device_are_refused(kind: Any, bridge: Any) -> None:
    if not kind.refuses_ports:
        pytest.skip(f"{kind.id}: no ports to check")
    profile = load_profile(kind.profile)
    wrong = msgspec.structs.replace(profile, ports=Ports("C", "A", "S3", "S1"))  # an RCX's wiring
    async with bridge(kind, wrong, profile, ready=False) as rig:
        stopped = await rig.event("stopped", timeout=10.0)
        assert "refused" in stopped.reason and "ports." in stopped.reason
        task = getattr(rig.service, "task", None)
        assert task is not None
        with pytest.raises(InvalidInput) as refused:
            await asyncio.wait_for(asyncio.shield(task), 5.0)
        assert refused.value.field.startswith("ports.")
        assert f"{rig.keys.root}/alive/{kind.token}" not in await rig.alive()
        assert rig.samples.get_nowait() is None
