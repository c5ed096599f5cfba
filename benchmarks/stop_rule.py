"""Overshoot of the two stop rules on the calibrated DIDI, same figures and seeds, in the same process:
`sample` (the 2006 Steerer: brake on the first sample at or past the target) against `tick` (the
brick brakes on the target tick, `stop_after`; the default).

    .venv/bin/python benchmarks/stop_rule.py [--robots 30]

Prints, per power level, the mean ticks past the target and the true end (x or θ) for both rules,
lejon2006 controller; asserts nothing.
"""

from __future__ import annotations

import argparse

import msgspec
import numpy as np

from lejon_bus.figures import plan
from lejon_bus.profile import load_profile
from schemas.figures import Figure, Rotate, Translate
from services.harness.batch import simulate_batch


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--robots", type=int, default=30)
    args = parser.parse_args()
    tick = load_profile("didi")
    sample = msgspec.structs.replace(tick, stop="sample")
    seeds = list(range(args.robots))
    print(
        f"DIDI, lejon2006, {args.robots} robots per cell: "
        "ticks past the target (mean of both wheels), true end"
    )
    print("figure          P   sample: past  end      tick: past  end      past tick/sample")
    for make, target, unit in ((Translate, 100.0, "cm"), (Rotate, 90.0, "°")):
        for power in range(8):
            figure: Figure = make(target, power=power)
            g = plan(figure, tick).target_ticks
            goal = np.array([[abs(g.left), abs(g.right)]])
            row = []
            for profile in (sample, tick):
                r = simulate_batch(profile, [figure] * len(seeds), seeds, controller="lejon2006")
                past = float(np.mean(np.abs(r.ticks) - goal))
                end = float(np.mean(r.truth_x if make is Translate else r.truth_theta_deg))
                row.append((past, end))
            (sp, se), (tp, te) = row
            ratio = f"{tp / sp:.2f}" if sp > 0 else "-"
            name = f"{make.__name__.lower()} {target:g}{unit}"
            print(f"{name:15} {power}   {sp:6.1f}  {se:7.1f}   {tp:9.1f}  {te:7.1f}   {ratio:>8}")


if __name__ == "__main__":
    main()
