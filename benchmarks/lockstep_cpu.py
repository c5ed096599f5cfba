"""CPU per time base of a three-process lockstep, per process and per thread.

On a shared machine the time bases per second of `lejon bench lockstep` swing with the other
other jobs' load; the CPU time each process spends per time base swings much less, and it says
where a time base goes: `lejon run --services rcx-sim`, `... steerer`, `... drive-model`, each
its own process, peers over TCP loopback, as `three-processes` in `lejon bench lockstep`. Each
run drives the bench's TRANSLATE (~N time bases at P5) and reads `/proc/PID/stat` and
`/proc/PID/task/*/stat` before and after it (clock ticks, 10 ms here: a 3000-time-base run
spends some 300 of them). With `--floor`, the same for zenoh's own cross-process ping-pong
(`services.bench.pong` and this process), per round trip.

    .venv/bin/python benchmarks/lockstep_cpu.py [--time-bases 3000] [--runs 3] [--floor]
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import os
import re
import statistics
import time
from pathlib import Path

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions, open_session
from schemas.drive import MotionEvent, SubmitPath, SubmitReply
from services.bench import lockstep
from services.bench.common import load_average, processes

TICK_S = 1.0 / os.sysconf("SC_CLK_TCK")
SERVICES = ("rcx-sim", "steerer", "drive-model")
_THREAD_NUMBER = re.compile(r"[-_]?\d+$")


def _cpu(stat: str) -> tuple[str, float]:
    """(comm, utime + stime in s) of a /proc stat line (comm may hold spaces, in parentheses)."""
    comm = stat[stat.index("(") + 1 : stat.rindex(")")]
    fields = stat[stat.rindex(")") + 2 :].split()
    return comm, (int(fields[11]) + int(fields[12])) * TICK_S


SWITCHES = "(context switches)"
"""Not a thread: the process's voluntary context switches (a thread that waits and is woken)."""


def snapshot(pid: int) -> tuple[float, dict[str, float]]:
    """The process's CPU seconds, its threads' by name (numbered threads summed: tx-0, tx-1) and,
    under SWITCHES, its threads' voluntary context switches."""
    _, total = _cpu(Path(f"/proc/{pid}/stat").read_text())
    threads: dict[str, float] = collections.defaultdict(float)
    for task in Path(f"/proc/{pid}/task").iterdir():
        try:
            comm, cpu = _cpu((task / "stat").read_text())
            status = (task / "status").read_text()
        except (FileNotFoundError, ProcessLookupError):
            continue  # a thread that ended
        threads[_THREAD_NUMBER.sub("", comm) or comm] += cpu
        switches = re.search(r"^voluntary_ctxt_switches:\s+(\d+)", status, re.M)
        threads[SWITCHES] += int(switches.group(1)) if switches else 0
    return total, dict(threads)


def per_unit(
    before: dict[str, tuple[float, dict[str, float]]],
    after: dict[str, tuple[float, dict[str, float]]],
    units: int,
) -> dict[str, tuple[float, dict[str, float]]]:
    """µs of CPU per time base (or round trip), per process and thread; switches per unit."""
    result = {}
    for name, (total, threads) in after.items():
        t0, th0 = before[name]
        per = {k: (v - th0.get(k, 0.0)) / units for k, v in threads.items() if v - th0.get(k, 0.0) > 0}
        result[name] = (
            (total - t0) / units * 1e6,
            {k: v if k == SWITCHES else v * 1e6 for k, v in per.items()},
        )
    return result


async def lockstep_run(
    time_bases: int, runs: int, pin: dict[str, int] | None = None
) -> list[tuple[float, dict[str, tuple[float, dict[str, float]]]]]:
    keys = Keys("bench-lockstep-cpu")
    endpoint = free_endpoint()
    common = ("--robot", keys.robot, "--mode", "lockstep", "--seed", "1", "--log-level", "ERROR")
    profile = load_profile("didi")
    figure = lockstep.figure_for(profile, time_bases)
    results = []
    with processes() as procs:
        pids = {"rcx-sim": procs.lejon("run", "--services", "rcx-sim", "--listen", endpoint, *common).pid}
        options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"})
        async with Bus(options) as client:
            for service in ("steerer", "drive-model"):
                pids[service] = procs.lejon("run", "--services", service, "--connect", endpoint, *common).pid
            for name, cpu in (pin or {}).items():
                os.sched_setaffinity(pids[name], {cpu})  # before its threads start: they inherit it
            finished = client.subscribe(keys.event("finished"), MotionEvent)
            wanted = {keys.alive(s) for s in SERVICES}
            async with asyncio.timeout(lockstep.READY_TIMEOUT_S):
                while await client.alive(keys.alive_all) != wanted:
                    await asyncio.sleep(0.05)
            last = 0
            for run in range(runs + 1):  # the first warms up
                before = {name: snapshot(pid) for name, pid in pids.items()}
                started = time.perf_counter()
                await client.query(keys.submit, SubmitPath([figure]), SubmitReply, timeout=5.0)
                event = await finished.get(lockstep.READY_TIMEOUT_S + 600.0)
                elapsed = time.perf_counter() - started
                after = {name: snapshot(pid) for name, pid in pids.items()}
                assert event.seq is not None
                steps, last = event.seq - last, event.seq
                if run:
                    results.append((steps / elapsed, per_unit(before, after, steps)))
    return results


async def floor_run(
    round_trips: int, runs: int
) -> list[tuple[float, dict[str, tuple[float, dict[str, float]]]]]:
    """zenoh's cross-process ping-pong (as `zenoh-floor-processes`), CPU per round trip."""
    endpoint = free_endpoint()
    results = []
    with processes() as procs:
        pong = procs.python("services.bench.pong", "--connect", endpoint, "--zenoh-mode", "peer")
        session = await asyncio.to_thread(open_session, BusOptions.for_daemon(listen=(endpoint,)))
        try:
            pids = {"ping (this process)": os.getpid(), "pong": pong.pid}
            await lockstep._ping(session, 100)  # warm up (and wait for the far end)
            for _ in range(runs):
                before = {name: snapshot(pid) for name, pid in pids.items()}
                started = time.perf_counter()
                await lockstep._ping(session, round_trips)
                elapsed = time.perf_counter() - started
                after = {name: snapshot(pid) for name, pid in pids.items()}
                count = lockstep.REPEATS * round_trips + 100  # _ping: 100 to warm up, REPEATS timed
                results.append((count / elapsed, per_unit(before, after, count)))
        finally:
            await asyncio.to_thread(session.close)
    return results


def report(
    title: str, unit: str, results: list[tuple[float, dict[str, tuple[float, dict[str, float]]]]]
) -> None:
    rates = [r for r, _ in results]
    print(f"\n{title}: {len(results)} runs, {unit}/s " + " / ".join(f"{r:,.0f}" for r in rates))
    names = list(results[0][1])
    total = [sum(p[0] for p in per.values()) for _, per in results]
    each = " / ".join(f"{t:,.0f}" for t in total)
    print(f"  CPU µs per {unit}, median (runs): all processes {statistics.median(total):,.0f} ({each})")
    for name in names:
        cpus = [per[name][0] for _, per in results]
        print(f"  {name:22s} {statistics.median(cpus):7,.0f}  ({' / '.join(f'{c:,.0f}' for c in cpus)})")
        threads: dict[str, list[float]] = collections.defaultdict(list)
        for _, per in results:
            for thread, cpu in per[name][1].items():
                threads[thread].append(cpu)
        for thread, cpu in sorted(threads.items(), key=lambda kv: -statistics.median(kv[1])):
            unit_note = " per unit" if thread == SWITCHES else ""
            print(f"      {thread:18s} {statistics.median(cpu):7,.1f}{unit_note}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--time-bases", type=int, default=lockstep.DEFAULT_TIME_BASES)
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--floor", action="store_true", help="also zenoh's cross-process ping-pong")
    parser.add_argument("--pin", metavar="CPUS", help="rcx-sim,steerer,drive-model on these CPUs, e.g. 0,1,0")
    args = parser.parse_args()
    pin = dict(zip(SERVICES, map(int, args.pin.split(",")), strict=True)) if args.pin else None
    print(f"load average {load_average():.2f}")
    report("three-process lockstep", "time base", asyncio.run(lockstep_run(args.time_bases, args.runs, pin)))
    if args.floor:
        report(
            "zenoh ping-pong across two processes",
            "round trip",
            asyncio.run(floor_run(args.time_bases, args.runs)),
        )
    print(f"load average {load_average():.2f}")


if __name__ == "__main__":
    main()
