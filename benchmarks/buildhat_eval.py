"""`lejon eval`-style accuracy through the Build HAT's bridge beside the same robot in process.

Through the HAT: the drive-model, the steerer and the bridge (the Build HAT device through the
real `buildhat` library, the fake HAT on a pty in this process, its serial link's delays) on the
wall clock, one SPIKE robot per seed, driving every size of TRANSLATE and ROTATE in turn as its
own path; the error is the true end pose (at standstill) against the commanded one, in the
frame of the pose it started from. In process: `services.evaluation.run.evaluate` of the same robots
(the same seeds: the same motors, wheels and axle, not the same slip: the fake HAT steps its
physics on its own clock; the same 100 Hz sensors, `[sim] sensor_update_ms`) and of POPULATION
robots, the reference without a few seeds' luck. The bridge run also records the samples'
intervals and ages, seq gaps and the position lines received.

    .venv/bin/python benchmarks/buildhat_eval.py [--runs 3] [--power 100]
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import math
import statistics
import time
from pathlib import Path

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.drive import MotionEvent, SubmitPath
from schemas.figures import Figure, Rotate, Translate
from schemas.profile import DriveParameters
from schemas.rcx import SensorSample, TruthPose
from services.daemon import RobotOptions, running_fleet
from services.evaluation.run import SIZES, evaluate
from services.hardware.buildhat.fake_device import FakeBuildHatDevice
from services.hardware.contract import WheelDevice

PROFILE = load_profile("spike")
FIGURES = ("translate", "rotate")
POPULATION = 600
"""Robots of the in-process reference population (seeds 0..599; seconds in the batch)."""


def figure(name: str, size: float, power: int) -> Figure:
    return Translate(size, power=power) if name == "translate" else Rotate(size, power=power)


def errors(start: TruthPose, end: TruthPose, name: str, size: float) -> tuple[float, float]:
    """(position cm, heading deg) of the true end against the commanded end, in the start's frame."""
    theta = math.radians(start.pose.theta_deg)
    dx, dy = end.pose.x_cm - start.pose.x_cm, end.pose.y_cm - start.pose.y_cm
    along = dx * math.cos(theta) + dy * math.sin(theta)
    across = -dx * math.sin(theta) + dy * math.cos(theta)
    turned = end.pose.theta_deg - start.pose.theta_deg
    target = (size, 0.0, 0.0) if name == "translate" else (0.0, 0.0, size)
    return math.hypot(along - target[0], across - target[1]), abs(turned - target[2])


async def standstill(truth: list[TruthPose], samples: int = 8, timeout: float = 5.0) -> TruthPose:
    """The true pose once it has not changed for `samples` samples."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        await asyncio.sleep(0.05)
        tail = truth[-samples:]
        if len(tail) == samples and all(t.pose == tail[-1].pose for t in tail):
            return tail[-1]
    raise TimeoutError("the robot did not come to rest")


async def through_the_hat(
    seed: int, power: int, stats: dict[str, list[float]]
) -> dict[tuple[str, float], tuple[float, float]]:
    endpoint = free_endpoint()
    keys = Keys("hat")

    def device(profile: DriveParameters, s: int) -> WheelDevice:
        return FakeBuildHatDevice(profile, seed=s)

    options = RobotOptions(PROFILE, mode="realtime", noise=True, device=device)
    out: dict[tuple[str, float], tuple[float, float]] = {}
    async with running_fleet(["hat"], options, seed, BusOptions.for_daemon(listen=(endpoint,))) as fleet:
        client = await Bus.open(BusOptions.for_client(connect=(endpoint,)))
        try:
            truth: list[TruthPose] = []
            samples: list[SensorSample] = []
            client.handle(client.subscribe(keys.truth, TruthPose), truth.append, "truth")
            client.handle(client.subscribe(keys.sensors, SensorSample), samples.append, "samples")
            events = client.subscribe(keys.events, MotionEvent)
            await client.alive(keys.alive_all, timeout=10.0)
            while len(truth) < 10:
                await asyncio.sleep(0.05)
            bridge = fleet.robots[0].services["rcx-sim"]
            reports0, cpu0, t0 = bridge.device.reports, time.process_time(), time.monotonic()  # type: ignore[attr-defined]
            for name in FIGURES:
                for size in SIZES[name]:
                    start = await standstill(truth)
                    await client.query_raw(
                        keys.submit, _encode(SubmitPath([figure(name, size, power)])), timeout=5.0
                    )
                    while (event := await events.get(60.0)).kind not in ("finished", "failed", "cancelled"):
                        pass
                    assert event.kind == "finished", event
                    out[(name, size)] = errors(start, await standstill(truth), name, size)
            elapsed = time.monotonic() - t0
            stats["cpu_per_s"].append((time.process_time() - cpu0) / elapsed)
            stats["reports_per_s"].append((bridge.device.reports - reports0) / elapsed)  # type: ignore[attr-defined]
            seqs = [s.seq for s in samples]
            stats["gaps"].append(sum(b - a - 1 for a, b in itertools.pairwise(seqs) if b > a))
            stats["samples"].append(len(samples))
            stats["interval"].extend(
                b.time_ms - a.time_ms for a, b in itertools.pairwise(samples) if b.seq == a.seq + 1
            )
            stats["age"].extend(s.age_ms for s in samples)
        finally:
            await client.close()
    return out


def _encode(message: object) -> bytes:
    from lejon_bus.codec import encode

    return encode(message)


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--power", type=int, default=PROFILE.power_max)
    args = parser.parse_args()
    print(f"load before {Path('/proc/loadavg').read_text().split()[:3]}")
    stats: dict[str, list[float]] = {
        k: [] for k in ("cpu_per_s", "reports_per_s", "gaps", "samples", "interval", "age")
    }
    hat = [asyncio.run(through_the_hat(seed, args.power, stats)) for seed in range(args.runs)]
    print(f"load after {Path('/proc/loadavg').read_text().split()[:3]}")
    reference, population = (
        evaluate(PROFILE, controllers=["lejon"], figures=FIGURES, powers=[args.power], runs=n, seed=0)
        for n in (args.runs, POPULATION)
    )
    print(
        f"{'figure':10s} {'size':>6s}  {'in process':>17s}  {f'{POPULATION} robots':>17s}  "
        f"{'through the HAT':>17s}  ratio: same seeds, {POPULATION} robots (the figure's own error)"
    )
    worst = 0.0
    for row, whole in zip(reference.rows, population.rows, strict=True):
        key = (row.figure, row.size)
        pos = statistics.mean(run[key][0] for run in hat)
        head = statistics.mean(run[key][1] for run in hat)
        ref_pos, ref_head = row.truth_error.position_cm, row.truth_error.heading_deg
        all_pos, all_head = whole.truth_error.position_cm, whole.truth_error.heading_deg
        own, same, expected = (
            (pos, ref_pos, all_pos) if row.figure == "translate" else (head, ref_head, all_head)
        )
        worst = max(worst, own / expected)
        print(
            f"{row.figure:10s} {row.size:6.0f}  {ref_pos:6.2f} cm {ref_head:5.2f}°  "
            f"{all_pos:6.2f} cm {all_head:5.2f}°  {pos:6.2f} cm {head:5.2f}°  "
            f"{own / same:.2f} {own / expected:.2f}"
        )
    print(f"worst ratio to the population {worst:.2f} ({args.runs} robots, power {args.power})")
    tb = PROFILE.time_base_ms
    print(
        f"samples {sum(stats['samples']):.0f}, seq gaps {sum(stats['gaps']):.0f}; interval median "
        f"{statistics.median(stats['interval']):.2f} ms p99 {pct(stats['interval'], 0.99):.2f} ms "
        f"(time base {tb} ms); "
        f"age median {statistics.median(stats['age']):.2f} ms p99 {pct(stats['age'], 0.99):.2f} ms"
    )
    print(
        f"position lines {statistics.mean(stats['reports_per_s']):.1f}/s (200 sent); whole process CPU "
        f"{100 * statistics.mean(stats['cpu_per_s']):.0f} % of a core "
        "(bridge, fake HAT, steerer, drive-model)"
    )


if __name__ == "__main__":
    main()
