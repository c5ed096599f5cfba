"""UMBmark on simulated robots of seeds 0..N-1 (each its own E_d, E_b), truth as measurement, in
process (services.calibration.umbmark.core.simulate_umbmark: the loop `lejon umbmark` drives
through the daemon).

    .venv/bin/python benchmarks/umbmark.py [--profile nxt] [--seeds 20] [--side 100] [--runs 80]
        [--turns 40] [--laps 10] [--no-heading] [--stream 0] [--method exact|formulas]
        [--iterations 1] [--check-runs N] [--plot FILE.png]

Per seed: the simulator's true E_d = d_r/d_l and E_b (effective axle / nominal, over the mean
rolling diameter / nominal: what a heading from ticks sees), UMBmark's estimate (the corrected
profile's D_R/D_L and axle / nominal) with its standard error (the exact fit's, from the runs'
scatter), E_max,syst before and after the correction (UMBmark again with the corrected profile,
same robot, on new slip noise: the simulator's `stream`, as the same robot drives new runs on
another day; on the same noise the after-runs would repeat the before-runs' scatter, which the
correction has absorbed, and flatter it), and the odometry error |true − odometric end position|
of a TRANSLATE 400 cm before and after (both on one more stream of their own: a paired
comparison). `--iterations k`: k corrections, each from a UMBmark on the last corrected profile
(each on a stream of its own). Only what a user could measure enters the estimate (the return
errors and the odometry's own figures); the simulator's draws are read here, to check it.
`--turns N --laps K`: the turn runs for E_b (umbmark.core.turn; `--turns 0`: squares only, as
before); `--no-heading`: the squares' return positions only (as before: the truth's heading left
out); the after-check and the floor drive squares only (E_max,syst is theirs). `--stream S`: the
estimate's UMBmark on noise stream S (0: the seed's own), the after-check and the floor on S + 1…
(fresh noise for a figure that was not looked at while developing). Asserts nothing; the figures
are deterministic, only the run time is noisy on a shared machine.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import numpy as np

from lejon_bus.profile import load_profile
from schemas.figures import Translate
from schemas.profile import DriveParameters
from services.calibration.umbmark.core import (
    METHODS,
    Umbmark,
    corrected_geometry,
    exact_geometry,
    simulate_umbmark,
    with_geometry,
)
from services.calibration.umbmark.procedure import LAPS, RUNS, TURNS
from services.harness.lockstep import simulate
from services.rcx_sim.physics import RcxSimBatch

T400_STREAM = 1000
"""The slip noise of the TRANSLATE 400 cm check, apart from every UMBmark's."""


def standard_error(points: tuple[tuple[float, float], ...]) -> float:
    """How far the centre of gravity of these runs may lie from its mean by chance alone (cm)."""
    if len(points) < 2:
        return math.nan
    p = np.array(points)
    return float(math.sqrt(p.var(axis=0, ddof=1).sum() / len(p)))


def t400_error(profile: DriveParameters, seed: int, runs: int) -> float:
    """The mean odometry error of `runs` TRANSLATE 400 cm of this robot, each on its own noise."""
    errors = []
    for k in range(runs):
        end = simulate(profile, [Translate(400.0)], seed=seed, stream=T400_STREAM + k)
        errors.append(math.hypot(end.truth.x_cm - end.odometry.x_cm, end.truth.y_cm - end.odometry.y_cm))
    return float(np.mean(errors))


def true_geometry(profile: DriveParameters, seed: int) -> DriveParameters:
    """The profile computing with the robot's own wheels and axle (the simulator's draws): the
    floor under any correction, for the benchmark only."""
    diameters, axle = RcxSimBatch(profile, [seed]).geometry()
    return with_geometry(
        profile,
        {
            "wheel_diameter_left_cm": float(diameters[0, 0]),
            "wheel_diameter_right_cm": float(diameters[0, 1]),
            "axle_effective_cm": float(axle[0]),
        },
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--profile", default="nxt")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--side", type=float, default=100.0)
    parser.add_argument("--runs", type=int, default=RUNS, help="runs per direction of each UMBmark")
    parser.add_argument("--turns", type=int, default=TURNS, help="turn runs per direction (0: squares only)")
    parser.add_argument("--laps", type=int, default=LAPS, help="whole rotations per turn run")
    parser.add_argument("--no-heading", action="store_true", help="the squares' return positions only")
    parser.add_argument("--stream", type=int, default=0, help="the estimate's noise stream (checks: S+1…)")
    parser.add_argument("--method", choices=METHODS, default="exact")
    parser.add_argument(
        "--variants",
        action="store_true",
        help="also the estimate from parts of the same runs (squares' positions only, ...)",
    )
    parser.add_argument("--iterations", type=int, default=1, help="corrections, each from the last UMBmark")
    parser.add_argument("--check-runs", type=int, default=None, help="runs of the after-UMBmark (--runs)")
    parser.add_argument("--t400-runs", type=int, default=5, help="TRANSLATE 400 cm runs per robot")
    parser.add_argument("--plot", type=Path, default=None, help="seed 0's return positions, before/after")
    args = parser.parse_args()
    profile = load_profile(args.profile)
    check_runs = args.check_runs or args.runs
    t0 = time.perf_counter()
    print(
        f"UMBmark {args.profile}, square {args.side:g} cm, {args.runs} runs per direction "
        f"({check_runs} after), {args.turns} turn runs of {args.laps} laps per direction, "
        f"{'positions only' if args.no_heading else 'positions and headings'}, noise stream {args.stream}, "
        f"seeds 0..{args.seeds - 1}, {args.iterations} correction(s), {args.method}"
    )
    print()
    print(
        "| seed | E_d−1 true | est (± sd) | E_b−1 true | est (± sd) | E_max,syst before | after | ratio "
        "| floor | T400 odo err before | after | floor |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    parts: dict[str, list[tuple[float, ...]]] = {}
    for seed in range(args.seeds):
        diameters, axle = RcxSimBatch(profile, [seed]).geometry()
        true_d = diameters[0, 1] / diameters[0, 0] - 1.0
        true_b = (axle[0] / profile.axle_cm) / (diameters[0].mean() / profile.wheel_diameter_cm) - 1.0

        def umbmark(p: DriveParameters, runs: int, stream: int, turns: int, seed: int = seed) -> Umbmark:
            return simulate_umbmark(
                p,
                args.side,
                runs,
                seed=seed,
                stream=stream,
                turns=turns,
                laps=args.laps,
                heading=not args.no_heading,
            )

        before = after = umbmark(profile, args.runs, args.stream, args.turns)
        if args.variants:
            for name, (part, weighted) in variants(before).items():
                fit = exact_geometry(part, weighted=weighted)
                parts.setdefault(name, []).append(
                    (true_d, fit.e_d - 1.0, fit.e_d_sd, true_b, fit.e_b - 1.0, fit.e_b_sd)
                )
        fixed = profile
        sd_d = sd_b = math.nan
        for k in range(args.iterations):  # UMBmark again on the corrected profile, corrected again
            if args.method == "exact":
                fit = exact_geometry(after)
                sd_d, sd_b = fit.e_d_sd, fit.e_b_sd
            fixed = with_geometry(fixed, corrected_geometry(fixed, after, args.method))
            last = k == args.iterations - 1  # the check: squares only (E_max,syst is theirs)
            after = umbmark(
                fixed, check_runs if last else args.runs, args.stream + k + 1, 0 if last else args.turns
            )
        if seed == 0 and args.plot is not None:
            plot_pair(before, after, args.plot, f"{args.profile} seed 0")
        oracle = true_geometry(profile, seed)
        floor = umbmark(oracle, check_runs, args.stream + args.iterations, 0)
        t400 = [t400_error(p, seed, args.t400_runs) for p in (profile, fixed, oracle)]
        row = (
            true_d,
            (fixed.wheel_diameter_right_cm or 0.0) / (fixed.wheel_diameter_left_cm or 1.0) - 1.0,
            true_b,
            (fixed.axle_effective_cm or 0.0) / profile.axle_cm - 1.0,
            before.e_max_syst_cm,
            after.e_max_syst_cm,
            *t400[:2],
            standard_error(after.cw),
            sd_d,
            sd_b,
            floor.e_max_syst_cm,
            t400[2],
        )
        rows.append(row)
        print(
            f"| {seed} | {row[0] * 1e3:+.2f}‰ | {row[1] * 1e3:+.2f}‰ ± {row[9] * 1e3:.2f} "
            f"| {row[2] * 1e3:+.2f}‰ | {row[3] * 1e3:+.2f}‰ ± {row[10] * 1e3:.2f} "
            f"| {row[4]:.2f} | {row[5]:.2f} | {row[4] / row[5]:.1f}× | {row[11]:.2f} "
            f"| {row[6]:.1f} | {row[7]:.1f} | {row[12]:.1f} |",
            flush=True,
        )
    a = np.array(rows)
    miss_d, miss_b = np.abs(a[:, 1] - a[:, 0]), np.abs(a[:, 3] - a[:, 2])
    within_d, within_b = miss_d <= 0.2 * np.abs(a[:, 0]), miss_b <= 0.2 * np.abs(a[:, 2])
    print()
    print(
        f"E_max,syst mean {a[:, 4].mean():.2f} → {a[:, 5].mean():.2f} cm "
        f"({a[:, 4].mean() / a[:, 5].mean():.1f}×), "
        f"median per-seed ratio {np.median(a[:, 4] / a[:, 5]):.1f}×"
    )
    for name, within, miss, true, sd in (
        ("E_d", within_d, miss_d, a[:, 0], a[:, 9]),
        ("E_b", within_b, miss_b, a[:, 2], a[:, 10]),
    ):
        own = (
            f"; the fit's own standard error median {np.median(sd) * 1e3:.2f}‰; "
            f"|est − true| ≤ 2 sd: {(miss <= 2 * sd).sum()} of {len(a)}; "
            f"20 % ≥ 2 sd (reachable by the runs' scatter) on {(0.2 * np.abs(true) >= 2 * sd).sum()}, "
            f"within 20 % among them {within[0.2 * np.abs(true) >= 2 * sd].sum()}; the misses: "
            + ", ".join(
                f"seed {i} |{name}−1| {abs(true[i]) * 1e3:.2f}‰ off {miss[i] * 1e3:.2f}‰ "
                f"({miss[i] / sd[i]:.1f} sd)"
                for i in np.flatnonzero(~within)
            )
            if not np.isnan(sd).any()
            else ""  # the formulas have none
        )
        print(
            f"{name} within 20 % of the true {name}−1: {within.sum()} of {len(a)}; median |est − true| "
            f"{np.median(miss) * 1e3:.2f}‰ (true |{name}−1| median {np.median(np.abs(true)) * 1e3:.2f}‰{own})"
        )
    print(
        f"floor: E_max,syst of UMBmark on the robot's own geometry (the simulator's draws: what no "
        f"correction can go below with {check_runs} runs) mean {a[:, 11].mean():.2f} cm, the best ratio "
        f"{a[:, 4].mean() / a[:, 11].mean():.1f}×; standard error of a centre of gravity after "
        f"{a[:, 8].mean():.2f} cm"
    )
    print(
        f"TRANSLATE 400 cm odometry error (mean of {args.t400_runs} runs per robot) mean "
        f"{a[:, 6].mean():.1f} → {a[:, 7].mean():.1f} cm ({a[:, 6].mean() / a[:, 7].mean():.1f}×; median "
        f"per robot {np.median(a[:, 6]):.1f} → {np.median(a[:, 7]):.1f}); on the robot's own geometry "
        f"{a[:, 12].mean():.1f} cm (the best ratio {a[:, 6].mean() / a[:, 12].mean():.1f}×)"
    )
    if parts:
        print()
        print("The estimate from parts of the same runs (the same noise):")
        print()
        print(
            "| runs used | E_d within 20 % | median sd E_d | E_b within 20 % | median sd E_b "
            "| E_b: 20 % ≥ 2 sd on | median |E_b est − true| |"
        )
        print("| --- | --- | --- | --- | --- | --- | --- |")
        for name, values in parts.items():
            v = np.array(values)
            ok_d = np.abs(v[:, 1] - v[:, 0]) <= 0.2 * np.abs(v[:, 0])
            ok_b = np.abs(v[:, 4] - v[:, 3]) <= 0.2 * np.abs(v[:, 3])
            print(
                f"| {name} | {ok_d.sum()} of {len(v)} | {np.median(v[:, 2]) * 1e3:.2f}‰ "
                f"| {ok_b.sum()} of {len(v)} "
                f"| {np.median(v[:, 5]) * 1e3:.2f}‰ | {(0.2 * np.abs(v[:, 3]) >= 2 * v[:, 5]).sum()} "
                f"| {np.median(np.abs(v[:, 4] - v[:, 3])) * 1e3:.2f}‰ |"
            )
    print(f"({time.perf_counter() - t0:.0f} s)")


def variants(u: Umbmark) -> dict[str, tuple[Umbmark, bool]]:
    """The same runs with parts left out, each with or without the weights: what each adds."""
    no_turns = dataclasses.replace(u, turn_cw=(), turn_ccw=(), turn_cw_figures=(), turn_ccw_figures=())
    squares = dataclasses.replace(no_turns, cw_theta=(), ccw_theta=())
    out = {
        "squares x, y, unweighted (the estimate before)": (squares, False),
        "squares x, y, weighted": (squares, True),
        "squares x, y, θ": (no_turns, True),
    }
    if u.turn_cw:
        out["squares x, y + turns θ"] = (dataclasses.replace(u, cw_theta=(), ccw_theta=()), True)
        out["squares x, y, θ + turns θ (all, the default)"] = (u, True)
    return out


def plot_pair(before: Umbmark, after: Umbmark, out: Path, label: str) -> None:
    from services.calibration.umbmark.report import plot

    plot(after, out, compare=before, labels=("before", "after"))
    print(f"plot ({label}): {out}")


if __name__ == "__main__":
    main()
