"""Simulation throughput: one robot at a time (`simulate`, as the services step it) against a batch
(`simulate_batch`, as the calibration runs it), same figures and seeds, in the same process.

    .venv/bin/python benchmarks/sim_throughput.py [--robots 200] [--distance 200]

Prints robot-time-bases per second for both and their ratio; asserts nothing.
"""

from __future__ import annotations

import argparse
import time

from lejon_bus.profile import load_profile
from schemas.figures import Translate
from services.harness import simulate, simulate_batch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", type=int, default=200)
    parser.add_argument("--distance", type=float, default=200.0, help="TRANSLATE distance in cm")
    args = parser.parse_args()
    profile = load_profile("didi")
    figure = Translate(args.distance, power=5)
    seeds = list(range(args.robots))

    started = time.perf_counter()
    single_steps = sum(simulate(profile, [figure], seed=s).steps for s in seeds)
    single_s = time.perf_counter() - started

    started = time.perf_counter()
    batch = simulate_batch(profile, [figure] * len(seeds), seeds)
    batch_s = time.perf_counter() - started
    batch_steps = int(batch.steps.sum())

    single_rate, batch_rate = single_steps / single_s, batch_steps / batch_s
    print(f"DIDI, TRANSLATE {args.distance:g} cm at P5, {args.robots} robots (seeds 0..{args.robots - 1})")
    print(f"one at a time: {single_steps} robot-time-bases in {single_s:.2f} s = {single_rate:,.0f} per s")
    print(f"batch:         {batch_steps} robot-time-bases in {batch_s:.2f} s = {batch_rate:,.0f} per s")
    same = batch_steps == single_steps
    print(f"batch / one at a time: {batch_rate / single_rate:.1f}x (same steps: {same})")


if __name__ == "__main__":
    main()
