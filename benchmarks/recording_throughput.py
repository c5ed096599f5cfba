"""Benchmark (prints figures, asserts nothing): `.venv/bin/python benchmarks/recording_throughput.py`.

`lejon record` on a fleet: a `lejon run --robots r0,...` daemon (lockstep: as fast as the loop
goes; or realtime at the profile's 100 ms) in one process, `lejon record --robots ... --duration S`
in another, and this process driving every robot on a long TRANSLATE. Figures per fleet size:
bus messages written per second (from the first to the last log time in the file), the Foxglove
messages written beside them, the file's size, and what was lost, counted twice: the
recorder's queue drops, and the gaps in each robot's `rcx/sensors` and `rcx/motors` sequence
numbers in the file (every time base has one of each; a gap is a lost one).

Options: --sizes 1,4,16 (lockstep) --realtime 16,64 --seconds S (10).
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
import time
from pathlib import Path

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.drive import Accepted, SubmitPath, SubmitReply
from schemas.figures import Translate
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


def gaps(seqs: list[int]) -> int:
    return sum(b - a - 1 for a, b in itertools.pairwise(seqs) if b > a + 1)


async def ready(bus: Bus, robots: list[str], timeout: float = 60.0) -> None:
    async with asyncio.timeout(timeout):
        for robot in robots:
            keys = Keys(robot)
            while len(await bus.alive(keys.alive_all)) < 3:
                await asyncio.sleep(0.1)


async def trial(size: int, mode: str, seconds: float, out: Path) -> dict[str, object]:
    robots = [f"r{i}" for i in range(size)]
    endpoint = free_endpoint()
    fleet = ",".join(robots)
    daemon = lejon("run", "--robots", fleet, "--mode", mode, "--listen", endpoint, "--log-level", "ERROR")
    recorder = None
    try:
        async with Bus(BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})) as bus:
            await ready(bus, robots)
            recorder = lejon("record", "--robots", fleet, "--out", str(out), "--connect", endpoint,
                             "--duration", str(seconds))  # fmt: skip
            await asyncio.sleep(1.0)  # the recorder's session is up (it prints when subscribed)
            for robot in robots:
                path = SubmitPath([Translate(2000.0)] * 100)  # longer than any trial
                reply = await bus.query(Keys(robot).submit, path, SubmitReply, timeout=10.0)
                assert isinstance(reply, Accepted), reply
            started = time.monotonic()
            _, err = await asyncio.to_thread(recorder.communicate, timeout=seconds + 60)
            wall = time.monotonic() - started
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
    return {
        "robots": size,
        "mode": mode,
        "messages": int(match.group(1)),
        "keys": int(match.group(2)),
        "seconds": float(match.group(3)),
        "per_s_while_driving": round(len(got.bus()) / span_s) if span_s else 0,
        "dropped": int(match.group(5)),
        "seq_gaps": lost,
        "foxglove_messages": len(got.messages) - len(got.bus()),
        "bytes": out.stat().st_size,
        "bytes_per_message": round(out.stat().st_size / max(1, int(match.group(1))), 1),
        "complete": got.complete,
        "wall_s": round(wall, 1),
    }


async def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sizes", default="1,4,16")
    parser.add_argument("--realtime", default="16,64")
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    runs = [(int(n), "lockstep") for n in args.sizes.split(",") if n]
    runs += [(int(n), "realtime") for n in args.realtime.split(",") if n]
    with tempfile.TemporaryDirectory() as tmp:
        for size, mode in runs:
            figure = await trial(size, mode, args.seconds, Path(tmp) / f"{mode}-{size}.mcap")
            print(json.dumps(figure), flush=True)


if __name__ == "__main__":
    asyncio.run(main())
