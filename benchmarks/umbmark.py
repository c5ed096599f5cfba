"""UMBmark on simulated robots of seeds 0..N-1 (each its own E_d, E_b), truth as measurement, in
process (services.umbmark.simulate_umbmark: the loop `lejon umbmark` drives through the daemon).

    .venv/bin/python benchmarks/umbmark.py [--profile nxt] [--seeds 20] [--side 100] [--runs 5]
        [--iterations 1]

Per seed: the simulator's true E_d = d_r/d_l and E_b (effective axle / nominal, over the mean
rolling diameter / nominal: what a heading from ticks sees), UMBmark's estimates (the corrected
profile's D_R/D_L and axle / nominal), E_max,syst
before and after the correction (UMBmark again with the corrected profile, same robot), its
floor (the standard error of a centre of gravity after the correction: the run-to-run scatter
that no correction of E_d and E_b takes out), and the odometry error |true − odometric end
position| of a TRANSLATE 400 cm before and after. Asserts nothing; the figures are deterministic,
only the run time is noisy on a shared machine.
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np

from lejon_bus.profile import load_profile
from schemas.figures import Translate
from services.harness import simulate
from services.rcx_sim.physics import RcxSimBatch
from services.umbmark import corrected_geometry, simulate_umbmark, with_geometry


def standard_error(points: tuple[tuple[float, float], ...]) -> float:
    """How far the centre of gravity of these runs may lie from its mean by chance alone (cm)."""
    if len(points) < 2:
        return math.nan
    p = np.array(points)
    return float(math.sqrt(p.var(axis=0, ddof=1).sum() / len(p)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--profile", default="nxt")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--side", type=float, default=100.0)
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=1, help="corrections, each from the last UMBmark")
    args = parser.parse_args()
    profile = load_profile(args.profile)
    t0 = time.perf_counter()
    print(
        f"UMBmark {args.profile}, square {args.side:g} cm, {args.runs} runs per direction, "
        f"seeds 0..{args.seeds - 1}, {args.iterations} correction(s)"
    )
    print()
    print(
        "| seed | E_d−1 true | est | E_b−1 true | est | E_max,syst before | after | ratio | floor "
        "| T400 odo err before | after |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for seed in range(args.seeds):
        diameters, axle = RcxSimBatch(profile, [seed]).geometry()
        true_d = diameters[0, 1] / diameters[0, 0] - 1.0
        true_b = (axle[0] / profile.axle_cm) / (diameters[0].mean() / profile.wheel_diameter_cm) - 1.0
        before = after = simulate_umbmark(profile, args.side, args.runs, seed=seed)
        fixed = profile
        for _ in range(args.iterations):  # UMBmark again on the corrected profile, corrected again
            fixed = with_geometry(fixed, corrected_geometry(fixed, after))
            after = simulate_umbmark(fixed, args.side, args.runs, seed=seed)
        t400 = []
        for p in (profile, fixed):
            end = simulate(p, [Translate(400.0)], seed=seed)
            t400.append(math.hypot(end.truth.x_cm - end.odometry.x_cm, end.truth.y_cm - end.odometry.y_cm))
        floor = max(standard_error(after.cw), standard_error(after.ccw))
        row = (
            true_d,
            (fixed.wheel_diameter_right_cm or 0.0) / (fixed.wheel_diameter_left_cm or 1.0) - 1.0,
            true_b,
            (fixed.axle_effective_cm or 0.0) / profile.axle_cm - 1.0,
            before.e_max_syst_cm,
            after.e_max_syst_cm,
            *t400,
            floor,
        )
        rows.append(row)
        print(
            f"| {seed} | {row[0] * 1e3:+.2f}‰ | {row[1] * 1e3:+.2f}‰ "
            f"| {row[2] * 1e3:+.2f}‰ | {row[3] * 1e3:+.2f}‰ "
            f"| {row[4]:.2f} | {row[5]:.2f} | {row[4] / row[5]:.1f}× | {row[8]:.2f} "
            f"| {row[6]:.1f} | {row[7]:.1f} |",
            flush=True,
        )
    a = np.array(rows)
    within_d = np.abs(a[:, 1] - a[:, 0]) <= 0.2 * np.abs(a[:, 0])
    within_b = np.abs(a[:, 3] - a[:, 2]) <= 0.2 * np.abs(a[:, 2])
    print()
    print(
        f"E_max,syst mean {a[:, 4].mean():.2f} → {a[:, 5].mean():.2f} cm "
        f"({a[:, 4].mean() / a[:, 5].mean():.1f}×), "
        f"median per-seed ratio {np.median(a[:, 4] / a[:, 5]):.1f}×"
    )
    print(
        f"E_d within 20 % of the true E_d−1: {within_d.sum()} of {len(a)}; median |est − true| "
        f"{np.median(np.abs(a[:, 1] - a[:, 0])) * 1e3:.2f}‰ "
        f"(true |E_d−1| median {np.median(np.abs(a[:, 0])) * 1e3:.2f}‰)"
    )
    print(
        f"E_b within 20 % of the true E_b−1: {within_b.sum()} of {len(a)}; median |est − true| "
        f"{np.median(np.abs(a[:, 3] - a[:, 2])) * 1e3:.2f}‰ "
        f"(true |E_b−1| median {np.median(np.abs(a[:, 2])) * 1e3:.2f}‰)"
    )
    print(
        f"floor (standard error of a centre of gravity after the correction, the non-systematic part "
        f"UMBmark cannot take out with {args.runs} runs): mean {a[:, 8].mean():.2f} cm; "
        f"E_max,syst after / floor: median {np.median(a[:, 5] / a[:, 8]):.1f}"
    )
    print(f"TRANSLATE 400 cm odometry error mean {a[:, 6].mean():.1f} → {a[:, 7].mean():.1f} cm")
    print(f"({time.perf_counter() - t0:.0f} s)")


if __name__ == "__main__":
    main()
