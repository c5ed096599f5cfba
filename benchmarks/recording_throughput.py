"""Benchmark (prints figures, asserts nothing): `.venv/bin/python benchmarks/recording_throughput.py`.

`lejon record` on a fleet: a `lejon run --robots r0,...` daemon (lockstep: as fast as the loop
goes; or realtime at the profile's 100 ms) in one process, `lejon record --robots ... --duration S`
in another, and this process driving every robot on a long TRANSLATE. Figures per fleet size:
bus messages written per second (from the first to the last log time in the file), the time
bases each robot ran per second (its `rcx/sensors` samples: 10 at 100 ms in real time), the Foxglove
messages written beside them, the file's size, and what was lost, counted twice: the
recorder's queue drops, and the gaps in each robot's `rcx/sensors` and `rcx/motors` sequence
numbers in the file (every time base has one of each; a gap is a lost one).

Then the recorder's own ceiling (`--flood`): this process publishes sensor samples on N robots'
keys as fast as it can, the recorder takes them; written per second and lost as above. Every
trial runs with the Foxglove topics and without (`--no-foxglove`).

Options: --sizes 1,4,16 (lockstep) --realtime 16,64 --flood 1,16 --seconds S (10).
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import re
import subprocess
import sys
import tempfile
from pathlib import Path

from lejon_bus.bridge import Bus
from lejon_bus.codec import encode
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.drive import Accepted, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import SensorSample
from services.recording.read import read_recording

ROOT = Path(__file__).resolve().parents[1]
LINE = re.compile(r"(\d+) messages on (\d+) keys in ([0-9.]+) s \((\d+)/s\), (\d+) dropped")


def lejon(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )


def gaps(seqs: list[int], step: int = 1) -> int:
    """Missing numbers in an increasing sequence that counts by `step`."""
    return sum((b - a) // step - 1 for a, b in itertools.pairwise(seqs) if b > a + step)


async def ready(bus: Bus, robots: list[str], timeout: float = 60.0) -> None:
    async with asyncio.timeout(timeout):
        for robot in robots:
            keys = Keys(robot)
            while len(await bus.alive(keys.alive_all)) < 3:
                await asyncio.sleep(0.1)


def recorded(recorder: subprocess.Popen[bytes], seconds: float) -> bytes:
    """The recorder's stderr once it exited."""
    _, err = recorder.communicate(timeout=3 * seconds + 60)
    return err


async def trial(
    size: int, mode: str, seconds: float, out: Path, extra: tuple[str, ...] = ()
) -> dict[str, object]:
    robots = [f"r{i}" for i in range(size)]
    endpoint = free_endpoint()
    fleet = ",".join(robots)
    daemon = lejon("run", "--robots", fleet, "--mode", mode, "--listen", endpoint, "--log-level", "ERROR")
    recorder = None
    try:
        async with Bus(BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})) as bus:
            await ready(bus, robots)
            for robot in robots:  # every robot drives before the recording starts
                path = SubmitPath([Translate(2000.0)] * 100)  # longer than any trial
                reply = await bus.query(Keys(robot).submit, path, SubmitReply, timeout=30.0)
                assert isinstance(reply, Accepted), reply
            recorder = lejon("record", "--robots", fleet, "--out", str(out), "--connect", endpoint,
                             "--duration", str(seconds), *extra)  # fmt: skip
            err = await asyncio.to_thread(recorded, recorder, seconds)
    finally:
        daemon.terminate()
        daemon.wait(20)
        if recorder is not None and recorder.poll() is None:
            recorder.kill()
    text = err.decode()
    match = LINE.search(text)
    assert match, text
    got = read_recording(out)
    lost = 0
    for robot in robots:
        for suffix in ("rcx/sensors", "rcx/motors"):
            key = f"lejon/{robot}/{suffix}"
            lost += gaps([json.loads(m.payload)["seq"] for m in got.messages if m.key == key])
    span_s = (got.messages[-1].log_time_ns - got.messages[0].log_time_ns) / 1e9 if got.messages else 0.0
    samples = sum(1 for m in got.bus() if m.key.endswith("/rcx/sensors"))
    return {
        "robots": size,
        "mode": mode,
        "messages": int(match.group(1)),
        "keys": int(match.group(2)),
        "seconds": float(match.group(3)),
        "per_s_while_driving": round(len(got.bus()) / span_s) if span_s else 0,
        "time_bases_per_robot_s": round(samples / size / span_s, 1) if span_s else 0.0,
        "dropped": int(match.group(5)),
        "seq_gaps": lost,
        "foxglove_messages": len(got.messages) - len(got.bus()),
        "bytes": out.stat().st_size,
        "bytes_per_message": round(out.stat().st_size / max(1, int(match.group(1))), 1),
        "complete": got.complete,
        "foxglove": "--no-foxglove" not in extra,
    }


async def flood(size: int, seconds: float, out: Path, extra: tuple[str, ...] = ()) -> dict[str, object]:
    """The recorder's own ceiling: this process publishes SensorSamples round-robin on `size`
    robots' `rcx/sensors` as fast as it can (RELIABLE: a slow receiver slows the publisher down);
    what is lost is each key's gaps in `seq` between its first and last recorded sample."""
    robots = [f"f{i}" for i in range(size)]
    endpoint = free_endpoint()
    async with Bus(BusOptions.for_daemon(listen=(endpoint,))) as bus:
        recorder = lejon("record", "--robots", ",".join(robots), "--out", str(out), "--connect", endpoint,
                         "--duration", str(3 * seconds + 2.0), *extra)  # fmt: skip
        assert recorder.stderr is not None
        await asyncio.to_thread(recorder.stderr.readline)  # "recording ... into": subscribed
        await asyncio.sleep(1.0)
        seq = 0
        deadline = asyncio.get_running_loop().time() + seconds
        while asyncio.get_running_loop().time() < deadline:
            for _ in range(50):
                seq += 1
                sample = SensorSample(seq, seq * 100.0, seq, seq)
                bus.put_raw(f"lejon/{robots[seq % size]}/rcx/sensors", encode(sample))
            await asyncio.sleep(0)
        err = await asyncio.to_thread(recorded, recorder, seconds)
    got = read_recording(out)
    lost = 0
    for robot in robots:
        lost += gaps([json.loads(m.payload)["seq"] for m in got.bus() if m.key.split("/")[1] == robot], size)
    span_s = (got.bus()[-1].log_time_ns - got.bus()[0].log_time_ns) / 1e9 if got.bus() else 0.0
    match = LINE.search(err.decode())
    assert match, err.decode()
    return {
        "robots": size,
        "mode": "flood",
        "published": seq,
        "messages": len(got.bus()),
        "per_s_written": round(len(got.bus()) / span_s) if span_s else 0,
        "dropped": int(match.group(5)),
        "seq_gaps": lost,
        "foxglove_messages": len(got.messages) - len(got.bus()),
        "bytes": out.stat().st_size,
        "foxglove": "--no-foxglove" not in extra,
    }


async def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sizes", default="1,4,16")
    parser.add_argument("--realtime", default="16,64")
    parser.add_argument("--seconds", type=float, default=10.0)
    parser.add_argument("--flood", default="1,16", help="robots of the synthetic flood ('' for none)")
    args = parser.parse_args()
    runs = [(int(n), "lockstep") for n in args.sizes.split(",") if n]
    runs += [(int(n), "realtime") for n in args.realtime.split(",") if n]
    with tempfile.TemporaryDirectory() as tmp:
        for size, mode in runs:
            for extra in ((), ("--no-foxglove",)):
                figure = await trial(size, mode, args.seconds, Path(tmp) / f"{mode}-{size}.mcap", extra)
                print(json.dumps(figure), flush=True)
        for size in [int(n) for n in args.flood.split(",") if n]:
            for extra in ((), ("--no-foxglove",)):
                figure = await flood(size, args.seconds, Path(tmp) / f"flood-{size}.mcap", extra)
                print(json.dumps(figure), flush=True)


if __name__ == "__main__":
    asyncio.run(main())
