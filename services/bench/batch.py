"""`lejon bench batch`: robot-time-bases per second of the batch simulation (engine + physics).

Robot i drives a TRANSLATE of 400 cm at P5 (about 80 time bases, the longest cell of the
calibration) with seed i through `simulate_batch`, as the calibration and the evaluation run it,
set-up included; small batches are repeated until MIN_SECONDS have passed so that a figure is not
one timer tick. A run of one robot and one of the smallest threaded batch first load the compiled
kernels (numba's cache), outside the timing.
"""

from __future__ import annotations

import time
from collections.abc import Sequence

import msgspec

from lejon_bus.profile import load_profile
from schemas.figures import Translate
from services import kernel_threads
from services.harness.batch import simulate_batch

DEFAULT_ROBOTS = (1, 100, 10_000, 100_000)
MIN_SECONDS = 0.5
FIGURE = Translate(400.0, power=5)


class BatchFigure(msgspec.Struct, frozen=True):
    robots: int
    robot_time_bases_per_s: float


def measure(robots: int) -> BatchFigure:
    profile = load_profile("didi")
    seeds = list(range(robots))
    figures = [FIGURE] * robots
    steps = 0
    started = time.perf_counter()
    while (elapsed := time.perf_counter() - started) < MIN_SECONDS or steps == 0:
        steps += int(simulate_batch(profile, figures, seeds).steps.sum())
    return BatchFigure(robots, steps / elapsed)


def run(sizes: Sequence[int] = ()) -> list[BatchFigure]:
    """`sizes` = the batch sizes (robots)."""
    profile = load_profile("didi")
    simulate_batch(profile, [Translate(1.0)], [0])  # load the compiled kernels, outside the timing
    threaded = kernel_threads.PARALLEL_ROBOTS  # and their threaded versions
    simulate_batch(profile, [Translate(1.0)] * threaded, list(range(threaded)))
    return [measure(n) for n in (sizes or DEFAULT_ROBOTS)]
