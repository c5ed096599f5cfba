"""`lejon bench fleet`: how many robots run in real time on this machine, as peers and via a router.

A trial starts N robots (ids `fleet-0..N-1`, each its own keys, tokens, seed and three services)
in realtime mode at DIDI's 100 ms time base, spread over one `lejon run --robots ...` process per
core, and gives each a long TRANSLATE. Then, for WINDOW_S, the benchmark watches every robot's
samples and motor commands: a command's latency is its arrival minus its sample's arrival (both
seen by the benchmark's session); a sample without its command within a time base is a missed
deadline. CPU share: the fleet processes' CPU time over the window per robot (1.0 = one core);
memory: their resident set per robot (the interpreter included). Topologies: `peers` (the fleet
processes and the benchmark meshed over TCP loopback) and `router` (all of them zenoh clients of
a `lejon router` process, the topology of a fleet across machines).

The sizes are tried in increasing order until one misses the target (< 0.1 % missed deadlines,
p99 ≤ 20 ms); `max_robots` is the largest size that met it (0: none did).
"""

from __future__ import annotations

import asyncio
import os
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import msgspec
import zenoh

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.drive import SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import MotorCommand, SensorSample
from services.bench.common import Spread, processes

Topology = Literal["peers", "router"]
TOPOLOGIES: tuple[Topology, ...] = ("peers", "router")
DEFAULT_ROBOTS = (50, 100, 150, 200, 300)
WINDOW_S = 10.0
WARM_UP_S = 2.0
READY_TIMEOUT_S = 120.0
TIME_BASE_S = 0.1
MAX_MISSED_SHARE = 0.001
MAX_P99_MS = 20.0
_CLOCK_TICKS = os.sysconf("SC_CLK_TCK")


class FleetFigure(msgspec.Struct, frozen=True):
    topology: str
    max_robots: int
    p99_ms: float
    missed_share: float
    cpu_share_per_robot: float
    rss_mb_per_robot: float


@dataclass(frozen=True)
class Trial:
    robots: int
    p99_ms: float
    missed_share: float
    cpu_share_per_robot: float
    rss_mb_per_robot: float

    @property
    def met(self) -> bool:
        return self.missed_share < MAX_MISSED_SHARE and self.p99_ms <= MAX_P99_MS


class _Arrivals:
    """(arrival time, robot, seq) of every sample and command, recorded on zenoh's threads."""

    def __init__(self) -> None:
        self.samples: list[tuple[float, str, int]] = []
        self.commands: list[tuple[float, str, int]] = []
        self._lock = threading.Lock()

    def recorder(
        self, into: list[tuple[float, str, int]], kind: type[SensorSample] | type[MotorCommand]
    ) -> Callable[[zenoh.Sample], None]:
        decoder = msgspec.json.Decoder(kind)

        def record(sample: zenoh.Sample) -> None:
            now = time.perf_counter()
            robot = str(sample.key_expr).split("/")[1]
            seq = decoder.decode(sample.payload.to_bytes()).seq
            with self._lock:
                into.append((now, robot, seq))

        return record


def _cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / _CLOCK_TICKS  # utime, stime


def _rss_mb(pid: int) -> float:
    for line in Path(f"/proc/{pid}/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024.0
    return 0.0


def _latencies(arrivals: _Arrivals, start: float, end: float) -> tuple[list[float], int]:
    """Latencies of the commands whose samples arrived in [start, end), and how many of those
    samples got no command within a time base (missed deadlines)."""
    with arrivals._lock:
        samples, commands = list(arrivals.samples), list(arrivals.commands)
    answered: dict[tuple[str, int], float] = {}
    for t, robot, seq in commands:
        answered.setdefault((robot, seq), t)
    latencies, missed = [], 0
    for t, robot, seq in samples:
        if not start <= t < end:
            continue
        reply = answered.get((robot, seq))
        if reply is None or reply - t > TIME_BASE_S:
            missed += 1
        if reply is not None:
            latencies.append(max(0.0, reply - t))
    return latencies, missed


async def trial(topology: Topology, robots: int) -> Trial:
    window_s = WINDOW_S
    ids = [f"fleet-{i}" for i in range(robots)]
    per_process = max(1, -(-robots // (os.cpu_count() or 1)))
    groups = [ids[i : i + per_process] for i in range(0, robots, per_process)]
    endpoint = free_endpoint()
    arrivals = _Arrivals()
    with processes() as procs:
        if topology == "router":
            procs.lejon("router", "--listen", endpoint)
            options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})
            link: tuple[str, ...] = ("--zenoh-mode", "client", "--connect", endpoint)
        else:
            options = BusOptions.for_daemon(listen=(endpoint,))
            link = ("--connect", endpoint)
        async with Bus(options) as bus:
            fleet = [
                procs.lejon(
                    "run",
                    "--robots",
                    ",".join(g),
                    "--seed",
                    str(i * per_process),
                    "--log-level",
                    "ERROR",
                    *link,
                )
                for i, g in enumerate(groups)
            ]
            async with asyncio.timeout(READY_TIMEOUT_S):
                while len(await bus.alive("lejon/*/alive/*", timeout=2.0)) < 3 * robots:
                    await asyncio.sleep(0.2)
            watchers = [
                bus.session.declare_subscriber(
                    "lejon/*/rcx/sensors", arrivals.recorder(arrivals.samples, SensorSample)
                ),
                bus.session.declare_subscriber(
                    "lejon/*/rcx/motors", arrivals.recorder(arrivals.commands, MotorCommand)
                ),
            ]
            path = SubmitPath([Translate(1.0e6)])
            await asyncio.gather(*(bus.query(Keys(r).submit, path, SubmitReply, timeout=10.0) for r in ids))
            await asyncio.sleep(WARM_UP_S)
            cpu_before = sum(_cpu_seconds(p.pid) for p in fleet)
            start = time.perf_counter()
            await asyncio.sleep(window_s)
            end = time.perf_counter()
            cpu = sum(_cpu_seconds(p.pid) for p in fleet) - cpu_before
            rss = sum(_rss_mb(p.pid) for p in fleet)
            await asyncio.sleep(TIME_BASE_S * 2)  # the commands of the window's last samples
            for watcher in watchers:
                watcher.undeclare()  # type: ignore[no-untyped-call]
    latencies, missed = _latencies(arrivals, start, end)
    spread = Spread.of_seconds(latencies) if latencies else Spread(float("inf"), float("inf"), float("inf"))
    total = max(1, len([s for s in arrivals.samples if start <= s[0] < end]))
    return Trial(robots, spread.p99_ms, missed / total, cpu / (end - start) / robots, rss / robots)


async def largest(topology: Topology, sizes: Sequence[int]) -> tuple[FleetFigure, list[Trial]]:
    trials: list[Trial] = []
    for robots in sorted(sizes):
        trials.append(await trial(topology, robots))
        if not trials[-1].met:
            break
    met = [t for t in trials if t.met]
    best = met[-1] if met else trials[0]
    figure = FleetFigure(
        topology,
        best.robots if met else 0,
        best.p99_ms,
        best.missed_share,
        best.cpu_share_per_robot,
        best.rss_mb_per_robot,
    )
    return figure, trials


async def run(sizes: Sequence[int] = ()) -> list[FleetFigure]:
    """`sizes` = the fleet sizes to try (robots); each trial's figures go to stderr."""
    figures = []
    for topology in TOPOLOGIES:
        figure, trials = await largest(topology, sizes or DEFAULT_ROBOTS)
        for t in trials:
            print(
                f"  fleet {topology} {t.robots} robots: p99 {t.p99_ms:.1f} ms, missed {t.missed_share:.4%}, "
                f"CPU {t.cpu_share_per_robot:.4f} core/robot, RSS {t.rss_mb_per_robot:.1f} MB/robot",
                file=sys.stderr,
                flush=True,
            )
        figures.append(figure)
    return figures
