"""Which part of the 2006 Steerer's reading (`[steerer2006]`) does what to the 2006 report's
tables: didi (today's reading), didi2006, and didi2006 with one rule reverted or another LeJOS
timer overhead, each through `services.calibration.calibrate` (tables 4.1, 4.3, 4.5).

    .venv/bin/python benchmarks/curves_2006.py [--seeds 30]

Prints one markdown row per variant: table 4.5's cells within ±6 cm / ±12° at P2–P7 and the mean
|sim − seed| of its M and B x, y, θ there, table 4.1's cells within ±3 cm, and table 4.3's mean
overshoot minus the 2006 report's per angle (target ±10°). Asserts nothing.
"""

from __future__ import annotations

import argparse
from typing import Any

import msgspec
import numpy as np

from lejon_bus.profile import load_profile
from schemas.profile import DriveParameters
from services.calibration.calibrate import CURVE_COUNTED, calibrate


def _variant(base: DriveParameters, **reading: Any) -> DriveParameters:
    return msgspec.structs.replace(base, steerer2006=msgspec.structs.replace(base.steerer2006, **reading))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seeds", type=int, default=30)
    args = parser.parse_args()
    didi2006 = load_profile("didi2006")
    variants: list[tuple[str, DriveParameters]] = [
        ("didi (today's reading)", load_profile("didi")),
        ("didi2006", didi2006),
        ('figure_end = "each"', _variant(didi2006, figure_end="each")),
        ('below_power_min = "float"', _variant(didi2006, below_power_min="float")),
        ('level_tie = "lowest"', _variant(didi2006, level_tie="lowest")),
        ('odometry = "arc"', _variant(didi2006, odometry="arc")),
        *((f"timer_overhead_ms = {ms}", _variant(didi2006, timer_overhead_ms=ms)) for ms in (0, 20, 30, 50)),
    ]
    print(
        "| variant | 4.5 within (P2–P7) | 4.5 mean abs M x, y, θ | 4.5 mean abs B x, y, θ "
        "| 4.1 within | 4.3 overshoot − 2006 (45°, 90°, 180°, 360°) |"
    )
    print("| --- | --- | --- | --- | --- | --- |")
    for label, profile in variants:
        cal = calibrate(profile, args.seeds)
        ok, total = cal.curve_within()
        counted = [c for c in cal.curve if c.power in CURVE_COUNTED]
        residuals = [np.subtract((*c.sim_m, *c.sim_b), (*c.seed_m, *c.seed_b)) for c in counted]
        err = np.mean(np.abs(residuals), axis=0)
        rotate = ", ".join(f"{sim - seed:+.1f}" for seed, sim, _, _ in cal.rotate_overshoot().values())
        print(
            f"| {label} | {ok} of {total} | {err[0]:.1f}, {err[1]:.1f}, {err[2]:.1f} | "
            f"{err[3]:.1f}, {err[4]:.1f}, {err[5]:.1f} | {cal.translate_within()} of 32 | {rotate} |",
            flush=True,
        )


if __name__ == "__main__":
    main()
