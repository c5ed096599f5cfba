"""What every benchmark shares: the machine, free endpoints, quantiles, and `lejon run` subprocesses.

Subprocesses are started before any session of theirs is opened (no fork after zenoh), are always
ended (SIGTERM, then SIGKILL after a grace period), and every wait on them is bounded.
"""

from __future__ import annotations

import os
import platform
import signal
import statistics
import subprocess
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import msgspec

STOP_GRACE_S = 5.0


class Machine(msgspec.Struct, frozen=True):
    cores: int
    cpu: str


def machine() -> Machine:
    """Logical cores and the CPU model (from /proc/cpuinfo where there is one)."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return Machine(os.cpu_count() or 1, cpu)


def load_average() -> float:
    """The 1-minute load average (0 where the platform has none): the noise of a figure."""
    try:
        return os.getloadavg()[0]
    except OSError:
        return 0.0


@dataclass(frozen=True)
class Spread:
    """Median, p99 and max of a list of durations, in ms."""

    median_ms: float
    p99_ms: float
    max_ms: float

    @classmethod
    def of_seconds(cls, samples: Sequence[float]) -> Spread:
        if not samples:
            raise ValueError("samples: must not be empty")
        ms = sorted(s * 1000.0 for s in samples)
        p99 = statistics.quantiles(ms, n=100, method="inclusive")[98] if len(ms) > 1 else ms[0]
        return cls(statistics.median(ms), p99, ms[-1])


class Processes:
    """`lejon run` (or `python -m MODULE`) subprocesses; their warnings go to our stderr."""

    def __init__(self) -> None:
        self._procs: list[subprocess.Popen[bytes]] = []

    def lejon(self, *args: str) -> subprocess.Popen[bytes]:
        return self.python("services.cli.main", *args)

    def python(self, module: str, *args: str) -> subprocess.Popen[bytes]:
        proc = subprocess.Popen(
            [sys.executable, "-m", module, *args], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL
        )
        self._procs.append(proc)
        return proc

    def stop(self) -> None:
        for proc in self._procs:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in self._procs:
            try:
                proc.wait(STOP_GRACE_S)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(STOP_GRACE_S)
        self._procs.clear()


@contextmanager
def processes() -> Iterator[Processes]:
    procs = Processes()
    try:
        yield procs
    finally:
        procs.stop()
