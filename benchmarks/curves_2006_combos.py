"""Combinations of the 2006 Steerer's readings (`[steerer2006]`): the setpoint from the
set-up levels, the figure ended on the reference wheel, the clamp and the LeJOS timer overhead,
each combination on didi2006 (tie `highest`, odometry `seed`; or `--profile`, e.g. a refit)
through `services.calibration.calibrate`.

    .venv/bin/python benchmarks/curves_2006_combos.py [--profile didi2006] [--seeds 20] [--first-seed 0]
        [--setpoint ideal levels] [--figure-end first reference each] [--below clamp float]
        [--overhead 0 20 40]

Prints one markdown row per combination: table 4.5's cells within ±6 cm / ±12° at P2–P7, which
ones (45°/180° at P2..P7), the mean |sim − seed| of M and B x, y, θ there, the P0 headings (M θ at
45° and 180°), table 4.1's cells within ±3 cm and whether table 4.3's mean overshoot is within
±10° of the 2006 report's at every angle. Asserts nothing.
"""

from __future__ import annotations

import argparse
import itertools
import time

import msgspec
import numpy as np

from lejon_bus.profile import load_profile
from services.calibration.calibrate import CURVE_COUNTED, calibrate


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--profile", default="didi2006", help="NAME|PATH whose [steerer2006] is varied")
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--first-seed", type=int, default=0)
    parser.add_argument("--setpoint", nargs="+", default=["ideal", "levels"])
    parser.add_argument("--figure-end", nargs="+", default=["first", "reference", "each"])
    parser.add_argument("--below", nargs="+", default=["clamp", "float"])
    parser.add_argument("--overhead", nargs="+", type=int, default=[0, 20, 40])
    parser.add_argument("--tie", nargs="+", default=["highest"])
    args = parser.parse_args()
    base = load_profile(args.profile)
    print(
        "| setpoint | figure_end | below_power_min | level_tie | overhead ms | 4.5 within (P2–P7) "
        "| which (45° / 180°, P2..P7) | 4.5 mean abs M x, y, θ | B x, y, θ | P0 M θ 45°, 180° "
        "| 4.1 within | 4.3 overshoot − 2006 | 4.3 met |"
    )
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    for setpoint, end, below, tie, ms in itertools.product(
        args.setpoint, args.figure_end, args.below, args.tie, args.overhead
    ):
        reading = msgspec.structs.replace(
            base.steerer2006,
            setpoint=setpoint,
            figure_end=end,
            below_power_min=below,
            level_tie=tie,
            timer_overhead_ms=ms,
        )
        start = time.monotonic()
        cal = calibrate(msgspec.structs.replace(base, steerer2006=reading), args.seeds, args.first_seed)
        ok, total = cal.curve_within()
        counted = [c for c in cal.curve if c.power in CURVE_COUNTED]
        which = " / ".join(
            "".join("✓" if c.within() else "·" for c in counted if c.angle == angle) for angle in (45, 180)
        )
        residuals = [np.subtract((*c.sim_m, *c.sim_b), (*c.seed_m, *c.seed_b)) for c in counted]
        err = np.mean(np.abs(residuals), axis=0)
        p0 = ", ".join(f"{c.sim_m[2]:+.0f}" for c in cal.curve if c.power == 0)
        overshoot = cal.rotate_overshoot().values()
        rotate = ", ".join(f"{sim - seed:+.1f}" for seed, sim, _, _ in overshoot)
        met = all(abs(sim - seed) <= 10.0 for seed, sim, _, _ in overshoot)
        print(
            f"| {setpoint} | {end} | {below} | {tie} | {ms} | {ok} of {total} | {which} | "
            f"{err[0]:.1f}, {err[1]:.1f}, {err[2]:.1f} | {err[3]:.1f}, {err[4]:.1f}, {err[5]:.1f} | {p0} | "
            f"{cal.translate_within()} of 32 | {rotate} | {'yes' if met else 'no'} |",
            flush=True,
        )
        print(f"<!-- {time.monotonic() - start:.0f} s -->", flush=True)


if __name__ == "__main__":
    main()
