"""`lejon replay`'s library: a recorded run published back and seen by a subscriber equals the
original (renamed where asked); the schedule keeps the recorded pace, `--until` and `--keys`."""

from __future__ import annotations

import asyncio
import sys
from pathlib import Path

import pytest
from recorded import Run, after_the_start, caught_up, daemon, drive, per_key, recording

from lejon_bus.bridge import Bus
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Delivery
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.figures import Rotate, Translate
from services.recording.channels import rename
from services.recording.read import Recorded, Recording, read_recording
from services.recording.replay import matches, replay, schedule

PROBE = "lejon-probe/replay"
ROOT = Path(__file__).resolve().parents[2]


async def _recorded(tmp_path: Path) -> tuple[Run, Recording]:
    out = tmp_path / "run.mcap"
    run = Run()
    async with daemon(["didi"]) as endpoint, recording(endpoint, ["didi"], out) as recorder:
        await drive(endpoint, ["didi"], [Translate(30.0), Rotate(-90.0)], run)
        await recorder.until(caught_up(run.seen), timeout=10.0)
    return run, read_recording(out)


@pytest.mark.asyncio
@pytest.mark.parametrize("robot", [None, "echo"], ids=["same-name", "renamed"])
async def test_that_a_replay_seen_by_a_subscriber_equals_the_original(
    tmp_path: Path, robot: str | None
) -> None:
    run, got = await _recorded(tmp_path)
    name = robot or "didi"
    endpoint = free_endpoint()
    async with (
        Bus(BusOptions.for_daemon(listen=(endpoint,))) as publisher,
        Bus(BusOptions.for_client(connect=(endpoint,))) as client,
    ):
        seen = client.subscribe_raw(f"lejon/{name}/**", Delivery.RELIABLE, 1 << 20)
        probe = client.subscribe_raw(PROBE)
        async with asyncio.timeout(10.0):  # until the publisher's session knows the subscriber
            while probe.get_nowait() is None:
                publisher.put_raw(PROBE, b"{}")
                await asyncio.sleep(0.02)
        plan = schedule(got, robot, speed=4.0)
        assert await replay(publisher, plan) == len(got.bus())
        received: list[tuple[str, bytes]] = []
        async with asyncio.timeout(10.0):
            while len(received) < len(got.bus()):
                raw = await seen.get(10.0)
                received.append((raw.key, raw.payload))
        assert seen.dropped == 0
    assert received == [(rename(m.key, name), m.payload) for m in got.bus()]  # the file's order
    assert per_key(after_the_start(received)) == per_key(  # and the file, what the run's subscriber saw
        [(rename(k, name), p) for k, p in after_the_start(run.seen)]
    )


def _recording(*times_s: float) -> Recording:
    keys = ["lejon/a/rcx/sensors", "lejon/a/rcx/motors", "lejon/a/drive/event/started", "/a/pose/true"]
    return Recording(
        messages=[
            Recorded(keys[i % len(keys)], b"{}", round(1e9 * (100.0 + t)), 0, "")
            for i, t in enumerate(times_s)
        ]
    )


def test_that_the_schedule_keeps_the_recorded_pace_divided_by_the_speed() -> None:
    rec = _recording(0.0, 0.1, 0.25, 0.3, 1.0)
    assert [s.at_s for s in schedule(rec)] == pytest.approx([0.0, 0.1, 0.25, 1.0])  # no Foxglove topic
    assert [s.at_s for s in schedule(rec, speed=2.0)] == pytest.approx([0.0, 0.05, 0.125, 0.5])
    assert [s.key for s in schedule(rec, until_s=0.2)] == ["lejon/a/rcx/sensors", "lejon/a/rcx/motors"]
    rcx = ["lejon/a/rcx/sensors", "lejon/a/rcx/motors", "lejon/a/rcx/sensors"]
    assert [s.key for s in schedule(rec, keys="rcx/*")] == rcx
    assert [s.key for s in schedule(rec, "b", keys="drive/**")] == ["lejon/b/drive/event/started"]
    assert matches("lejon/a/drive/event/finished", "lejon/*/drive/event/*")


def test_that_bad_replay_input_is_refused() -> None:
    rec = _recording(0.0)
    with pytest.raises(InvalidInput, match="speed"):
        schedule(rec, speed=0.0)
    with pytest.raises(InvalidInput, match="until"):
        schedule(rec, until_s=-1.0)
    two = Recording(
        messages=[Recorded("lejon/a/x/y", b"{}", 0, 0, ""), Recorded("lejon/b/x/y", b"{}", 0, 0, "")]
    )
    with pytest.raises(InvalidInput, match="robot"):
        schedule(two, "c")


@pytest.mark.asyncio
async def test_that_replay_waits_for_each_offset_on_its_clock() -> None:
    clock = [0.0]
    waits: list[float] = []

    async def sleep(seconds: float) -> None:
        waits.append(seconds)
        clock[0] += seconds

    class Sink:
        def __init__(self) -> None:
            self.put: list[tuple[float, str]] = []

        def put_raw(self, key: str, payload: bytes, delivery: object = None) -> None:
            self.put.append((clock[0], key))

    sink = Sink()
    plan = schedule(_recording(0.0, 0.5, 0.5, 2.0), speed=2.0)
    await replay(sink, plan, sleep, lambda: clock[0])  # type: ignore[arg-type]
    assert [t for t, _ in sink.put] == pytest.approx([0.0, 0.25, 0.25])
    assert waits == pytest.approx([0.25])


@pytest.mark.asyncio
async def test_that_lejon_replay_publishes_the_recording_to_a_listening_subscriber(tmp_path: Path) -> None:
    _, got = await _recorded(tmp_path)
    endpoint = free_endpoint()
    async with Bus(BusOptions.for_daemon(listen=(endpoint,))) as listener:
        seen = listener.subscribe_raw("lejon/copy/**", Delivery.RELIABLE, 1 << 20)
        args = [
            "replay",
            str(tmp_path / "run.mcap"),
            "--robot",
            "copy",
            "--speed",
            "8",
            "--connect",
            endpoint,
        ]
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "services.cli.main", *args, cwd=ROOT, stderr=asyncio.subprocess.PIPE
        )
        _, err = await asyncio.wait_for(proc.communicate(), 30.0)
        assert proc.returncode == 0, err.decode()
        assert f"{len(got.bus())} messages published" in err.decode()
        received: list[tuple[str, bytes]] = []
        async with asyncio.timeout(10.0):
            while len(received) < len(got.bus()):
                raw = await seen.get(10.0)
                received.append((raw.key, raw.payload))
    assert received == [(rename(m.key, "copy"), m.payload) for m in got.bus()]
