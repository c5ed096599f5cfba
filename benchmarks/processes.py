"""What the benchmarks that start `lejon run` processes share: starting one, waiting until it
listens, and printing latencies (a benchmark imports it as `processes`: Python puts this folder
on the path of a script run from it)."""

from __future__ import annotations

import asyncio
import socket
import statistics
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def lejon_run(*args: str) -> subprocess.Popen[bytes]:
    """`lejon run ARGS` in a process of its own, its output dropped."""
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", "run", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


async def listening(endpoint: str, timeout: float = 15.0) -> None:
    """Until a TCP endpoint accepts (a process that is starting up; bounded polling)."""
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    loop = asyncio.get_running_loop()
    deadline = loop.time() + timeout
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=0.2):
                return
        except OSError:
            if loop.time() > deadline:
                raise
            await asyncio.sleep(0.05)


def percentiles(ms: list[float]) -> str:
    """Median, p99 and max of latencies in milliseconds."""
    ms = sorted(ms)
    p99 = ms[min(len(ms) - 1, round(0.99 * (len(ms) - 1)))]
    return f"p50 {statistics.median(ms):6.1f} ms  p99 {p99:6.1f} ms  max {ms[-1]:6.1f} ms  (n={len(ms)})"
