"""`lejon eval` speed: the batch (`simulate_paths`, as `evaluate` runs it) against the same robots one
by one (`simulate`, as the services step them), same paths, seeds and settings, in the same
process; then the default matrix (every figure, size and power level, 20 runs, four controllers).

    .venv/bin/python benchmarks/eval_speed.py [--runs 5] [--powers 4,7] [--no-default]

Prints both times, their ratio, the largest end-pose difference between the two (0: one
implementation) and the load average; asserts nothing. The target: the default matrix
under 60 s on the 2-core machine.
"""

from __future__ import annotations

import argparse
import os
import time

from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.figures import Frame
from services.evaluation.run import CONTROLLERS, cells, evaluate, figure_path
from services.harness.batch import simulate_paths
from services.harness.course import COURSE
from services.harness.lockstep import simulate

SMALL_SIZES = {"translate": [100.0], "rotate": [90.0], "curve": [90.0], "course": [0.0]}


def _gap(a: Pose, b: Pose) -> float:
    return max(abs(a.x_cm - b.x_cm), abs(a.y_cm - b.y_cm), abs(a.theta_deg - b.theta_deg))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--runs", type=int, default=5, help="robots per cell of the small matrix")
    parser.add_argument("--powers", default="4,7", help="power levels of the small matrix")
    parser.add_argument("--no-default", action="store_true", help="skip the default matrix")
    args = parser.parse_args()
    profile = load_profile("didi")
    powers = [int(p) for p in args.powers.split(",")]
    grid = cells(list(SMALL_SIZES), SMALL_SIZES, powers)
    paths = [figure_path(c.figure, c.size, c.power, COURSE) for c in grid for _ in range(args.runs)]
    seeds = [r for _ in grid for r in range(args.runs)]
    print(f"load average {os.getloadavg()[0]:.1f} (2 cores shared: figures are noisy)")
    print(f"small matrix: {len(grid)} cells × {args.runs} runs × {len(CONTROLLERS)} controllers")
    batch_s = single_s = gap = 0.0
    for name in CONTROLLERS:
        correct = name == "lejon"  # as evaluate() runs them: the baselines as the 2006 software did
        frame: Frame = "path" if correct else "figure"
        started = time.perf_counter()
        batch = simulate_paths(profile, paths, seeds, controller=name, correct=correct, frame=frame)
        batch_s += time.perf_counter() - started
        started = time.perf_counter()
        single = [
            simulate(profile, p, controller=name, seed=s, correct=correct, frame=frame)
            for p, s in zip(paths, seeds, strict=True)
        ]
        single_s += time.perf_counter() - started
        for i, one in enumerate(single):
            gap = max(gap, _gap(batch.truth[i][-1], one.truth), _gap(batch.odometry[i][-1], one.odometry))
    print(f"one by one: {single_s:.2f} s")
    print(f"batch:      {batch_s:.2f} s")
    print(f"ratio:      {single_s / batch_s:.1f}× (largest end-pose difference {gap:.3g})")
    if args.no_default:
        return
    started = time.perf_counter()
    result = evaluate(profile, course=COURSE, runs=20)
    seconds = time.perf_counter() - started
    print(
        f"default matrix: {len(result.rows) // len(CONTROLLERS)} cells × 20 runs × {len(CONTROLLERS)} "
        f"controllers in {seconds:.1f} s "
        f"(target < 60 s; load average now {os.getloadavg()[0]:.1f})"
    )


if __name__ == "__main__":
    main()
