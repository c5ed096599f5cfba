"""Each part of the `lejon` controller must earn its place: `lejon eval` with one part taken out.

Prints, per variant, the headline errors (means over DIDI's power levels 2-7 and the sizes of each
figure, true end pose against the commanded one) and the mean figure time. Run:

    .venv/bin/python benchmarks/lejon_ablation.py [--runs 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import msgspec
import numpy as np

from lejon_bus.profile import load_profile
from schemas.profile import DriveParameters
from services.demo import COURSE
from services.evaluation import Row, evaluate


def variants(base: DriveParameters) -> dict[str, tuple[DriveParameters, bool]]:
    c = base.control

    def with_control(**changes: float) -> DriveParameters:
        return msgspec.structs.replace(base, control=msgspec.structs.replace(c, **changes))

    return {
        "lejon (all parts)": (base, True),
        "no MoveMentor": (base, False),
        "no coast anticipation (coast_ms = 0)": (with_control(coast_ms=0.0), True),
        "no deceleration ramp (decel ×100)": (with_control(decel=c.decel * 100.0), True),
        "no acceleration ramp (accel ×100)": (with_control(accel=c.accel * 100.0), True),
        "no cross-track feedback (lateral_gain = 0)": (with_control(lateral_gain=0.0), True),
        "no heading loop (heading_time ×1000)": (
            with_control(heading_time_ms=c.heading_time_ms * 1000.0),
            True,
        ),
    }


def headline(rows: list[Row]) -> str:
    def m(figure: str, value: str) -> float:
        return float(np.mean([getattr(r, value) for r in rows if r.figure == figure]))

    def e(figure: str, field: str) -> float:
        return float(np.mean([getattr(r.truth_error, field) for r in rows if r.figure == figure]))

    return (
        f"{e('translate', 'along_cm'):6.2f} {e('translate', 'position_cm'):6.2f} "
        f"{e('rotate', 'heading_deg'):6.1f} {e('curve', 'position_cm'):6.2f} {e('curve', 'heading_deg'):6.1f} "
        f"{e('course', 'position_cm'):6.2f} {m('course', 'time_s'):6.1f} {m('translate', 'time_s'):6.2f}"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    base = load_profile("didi")
    print(f"DIDI, noise on, P2-P7, {args.runs} runs per cell (seeds {args.seed}..), controller lejon")
    print(
        f"{'variant':44} {'T along':>6} {'T pos':>6} {'R head':>6} {'C pos':>6} {'C head':>6} "
        f"{'course':>6} {'c. s':>6} {'T s':>6}"
    )
    for name, (profile, correct) in variants(base).items():
        started = time.perf_counter()
        result = evaluate(
            profile,
            controllers=["lejon"],
            powers=range(2, 8),
            runs=args.runs,
            seed=args.seed,
            correct=correct,
            course=COURSE,
        )
        print(f"{name:44} {headline(result.rows)}   ({time.perf_counter() - started:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
