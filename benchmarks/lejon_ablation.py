"""Each part of the `lejon` controller must earn its place: `lejon eval` with one part taken out.

Prints, per variant, means over DIDI's power levels 2-7 and the sizes of each figure: TRANSLATE
along-track truth error and control (odometric vs commanded) position error, ROTATE heading truth
error, CURVE truth and control position error, the course's truth and control closure, and the mean
times of the course and of a TRANSLATE. Run:

    .venv/bin/python benchmarks/lejon_ablation.py [--runs 20] [--seed 0]
"""

from __future__ import annotations

import argparse
import time

import msgspec
import numpy as np

from lejon_bus.profile import load_profile
from schemas.profile import DriveParameters
from services.evaluation.run import Row, evaluate
from services.harness.course import COURSE


def variants(base: DriveParameters) -> dict[str, tuple[DriveParameters, bool]]:
    c = base.control

    def with_control(**changes: float) -> DriveParameters:
        return msgspec.structs.replace(base, control=msgspec.structs.replace(c, **changes))

    return {
        "lejon (all parts)": (base, True),
        "no MoveMentor": (base, False),
        "no coast anticipation (coast_ms = 0)": (with_control(coast_ms=0.0), True),
        "no acceleration ramp (accel ×100)": (with_control(accel=c.accel * 100.0), True),
        "no cross-track feedback (lateral_gain = 0)": (with_control(lateral_gain=0.0), True),
        "no heading loop (heading_time ×1000)": (
            with_control(heading_time_ms=c.heading_time_ms * 1000.0),
            True,
        ),
        "no heading damping (heading_damping = 0)": (with_control(heading_damping=0.0), True),
        "no headroom (headroom = 1)": (with_control(headroom=1.0), True),
    }


def headline(rows: list[Row]) -> str:
    def m(figure: str, value: str) -> float:
        return float(np.mean([getattr(r, value) for r in rows if r.figure == figure]))

    def e(figure: str, kind: str, field: str) -> float:
        return float(np.mean([getattr(getattr(r, kind), field) for r in rows if r.figure == figure]))

    t, c = "truth_error", "control_error"
    cells = [
        f"{e('translate', t, 'along_cm'):6.2f}",
        f"{e('translate', c, 'position_cm'):6.2f}",
        f"{e('rotate', t, 'heading_deg'):6.1f}",
        f"{e('curve', t, 'position_cm'):6.2f}",
        f"{e('curve', c, 'position_cm'):6.2f}",
        f"{e('course', t, 'position_cm'):6.2f}",
        f"{e('course', c, 'position_cm'):6.2f}",
        f"{m('course', 'time_s'):6.1f}",
        f"{m('translate', 'time_s'):6.2f}",
    ]
    return " ".join(cells)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    base = load_profile("didi")
    print(f"DIDI, noise on, P2-P7, {args.runs} runs per cell (seeds {args.seed}..), controller lejon")
    print(
        f"{'variant':44} {'T alng':>6} {'T ctl':>6} {'R head':>6} {'C pos':>6} {'C ctl':>6} "
        f"{'course':>6} {'co ctl':>6} {'co s':>6} {'T s':>6}"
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
