"""`lejon record`'s library: a simulated run recorded over a real zenoh loopback session, read back
with the mcap reader, equals what a plain subscriber saw: every message, in order, each valid
against its channel's schema; bounded by size; readable after SIGKILL; a clean file after SIGTERM."""

from __future__ import annotations

import asyncio
import json
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from mcap.reader import make_reader
from recorded import Run, after_the_start, caught_up, daemon, drive, per_key, recording
from schema_validators import validator

from lejon_bus.net import free_endpoint
from schemas.figures import Curve, Rotate, Translate
from services.recording.channels import schema_of
from services.recording.read import read_recording
from services.recording.writer import RecordingWriter

ROOT = Path(__file__).resolve().parents[2]
PATH = [Translate(40.0), Rotate(90.0), Curve(30.0, -60.0, power=5)]


async def _record(tmp_path: Path, robots: list[str], mode: str = "lockstep") -> tuple[Run, Path]:
    out = tmp_path / "run.mcap"
    run = Run()
    async with daemon(robots, mode) as endpoint, recording(endpoint, robots, out) as recorder:
        await drive(endpoint, robots, PATH, run)
        await recorder.until(caught_up(run.seen), timeout=10.0)
    assert run.dropped == 0 and recorder.dropped == 0
    return run, out


@pytest.mark.asyncio
async def test_that_a_lockstep_run_read_back_equals_what_a_subscriber_saw(tmp_path: Path) -> None:
    run, out = await _record(tmp_path, ["didi"])
    got = read_recording(out)
    assert got.complete and got.error == ""
    assert len(run.seen) > 100
    recorded = after_the_start([(m.key, m.payload) for m in got.bus()])
    assert len(recorded) == len(after_the_start(run.seen))
    assert per_key(recorded) == per_key(after_the_start(run.seen))
    for m in got.bus():
        errors = list(validator(m.schema).iter_errors(json.loads(m.payload)))
        assert errors == [], (m.key, errors[0].message)
        assert got.schemas[m.schema] == schema_of(m.schema)
    assert got.metadata["lejon"]["robots"] == "didi"
    assert [m.log_time_ns for m in got.messages] == sorted(m.log_time_ns for m in got.messages)
    sensors = [m for m in got.bus() if m.key.endswith("rcx/sensors")]
    assert [m.publish_time_ns for m in sensors] == [
        round(json.loads(m.payload)["time_ms"] * 1e6) for m in sensors
    ]


@pytest.mark.asyncio
async def test_that_a_realtime_fleet_is_recorded_whole_per_robot(tmp_path: Path) -> None:
    robots = ["a", "b"]
    run, out = await _record(tmp_path, robots, mode="realtime")
    got = read_recording(out)
    for robot in robots:  # the robots' clocks run before and after: the subscriber saw a stretch
        mine = per_key([(k, p) for k, p in run.seen if k.split("/")[1] == robot])
        assert sum(map(len, mine.values())) > 100
        recorded = per_key([(m.key, m.payload) for m in got.bus() if m.key.split("/")[1] == robot])
        assert all(contiguous(seen, recorded.get(key, [])) for key, seen in mine.items())
    assert len(got.bus()) >= len(run.seen)
    with out.open("rb") as f:  # the official reader with the summary: one channel per key
        reader = make_reader(f)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        assert summary.statistics.message_count == len(got.messages)
        assert {c.topic for c in summary.channels.values()} == {m.key for m in got.messages}
        assert {m.key for m in got.bus()} < {m.key for m in got.messages}  # the Foxglove topics beside
        assert reader.get_header().profile == "lejon"


def contiguous(part: list[bytes], whole: list[bytes]) -> bool:
    """`part` is a run of consecutive items of `whole`."""
    if not part:
        return True
    start = whole.index(part[0])
    return whole[start : start + len(part)] == part


def test_that_the_size_limit_holds(tmp_path: Path) -> None:
    out = tmp_path / "small.mcap"
    writer = RecordingWriter(out, max_bytes=64 * 1024, chunk_bytes=8 * 1024)
    payload = json.dumps({"seq": 1, "time_ms": 100.0, "ticks": {"left": 1, "right": 2}}).encode()
    written = 0
    while writer.add("lejon/didi/rcx/sensors", payload, written):
        written += 1
    writer.finish()
    assert written > 100
    assert out.stat().st_size <= 64 * 1024
    assert len(read_recording(out).bus()) == written


def _lejon(*args: str) -> subprocess.Popen[bytes]:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", *args], cwd=ROOT, env=env, stderr=subprocess.PIPE
    )


async def _until_size(path: Path, size: int, timeout: float = 20.0) -> None:
    async with asyncio.timeout(timeout):
        while not path.exists() or path.stat().st_size < size:
            await asyncio.sleep(0.05)


@pytest.mark.asyncio
@pytest.mark.parametrize("how", [signal.SIGTERM, signal.SIGINT, signal.SIGKILL], ids=lambda s: s.name)
async def test_that_lejon_record_leaves_a_readable_file_when_stopped(
    tmp_path: Path, how: signal.Signals
) -> None:
    """A realtime robot drives; `lejon record` in its own process is stopped by `how`: a complete
    file after SIGTERM or Ctrl-C, the flushed chunks after SIGKILL."""
    out = tmp_path / "run.mcap"
    async with daemon(["didi"], mode="realtime") as endpoint:
        proc = _lejon("record", "--robot", "didi", "--out", str(out), "--connect", endpoint)
        try:
            run = Run()
            drive_task = asyncio.ensure_future(drive(endpoint, ["didi"], [Translate(300.0)], run))
            await _until_size(out, 2048)  # a second flush: a chunk of messages on disk
            proc.send_signal(how)
            _, err = await asyncio.to_thread(proc.communicate, timeout=20)
        finally:
            if proc.poll() is None:
                proc.kill()
                proc.wait(5)
            drive_task.cancel()
            await asyncio.gather(drive_task, return_exceptions=True)
    got = read_recording(out)
    assert len(got.messages) > 10
    assert got.bus() and all(m.key.startswith("lejon/didi/") for m in got.bus())
    if how == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL
    else:
        assert proc.returncode == 0, err.decode()
        assert got.complete and got.error == ""
        assert b"0 dropped" in err


def test_that_an_endpoint_is_free() -> None:  # the helpers above never meet a user's daemon
    assert not free_endpoint().endswith(":7447")
