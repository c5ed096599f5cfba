"""Where a batch's time goes, phase by phase (prints, asserts nothing).

    .venv/bin/python benchmarks/batch_phases.py 10000             # robots (default 10,000)
    NUMBA_NUM_THREADS=1 .venv/bin/python benchmarks/batch_phases.py  # the kernels on one thread
    mkdir -p /tmp/main && git archive main | tar -x -C /tmp/main       # another version of the code,
    PYTHONPATH=/tmp/main .venv/bin/python benchmarks/batch_phases.py    # measured beside

The run of `lejon bench batch` (robot i drives a TRANSLATE of 400 cm at P5 with seed i through
`simulate_batch`, set-up included), with a wall-clock and a CPU timer wrapped around each part of
the harness, the engine and the physics. Phases nest: "physics: step (all)" holds the physics'
kernels and its numpy glue, "engine: step (all)" the lejon kernel and the engine's numpy glue;
the rest of the total is the harness's own loop, its results and the timers' own cost (~1 µs a
call). "CPU s" counts every thread of the process while the phase runs (the kernels' threads,
and the leg ends' thread when it runs beside the physics), "its thread's CPU s" only the thread
that runs the phase (the total's: the main thread's). On a machine shared with others the CPU
columns are the steadier ones (the wall one is the share of the cores this process got).
"""

from __future__ import annotations

import functools
import sys
import time
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import numba

from lejon_bus import navigation
from lejon_bus.profile import load_profile
from schemas.figures import Translate
from services.harness import batch as harness
from services.rcx_sim import kernel, physics
from services.steerer import engine
from services.steerer.controllers import lejon_kernel

WALL: defaultdict[str, float] = defaultdict(float)
CPU: defaultdict[str, float] = defaultdict(float)
THREAD: defaultdict[str, float] = defaultdict(float)


def timed(label: str, f: Callable[..., Any]) -> Callable[..., Any]:
    @functools.wraps(f)
    def wrapped(*args: Any, **kwargs: Any) -> Any:
        wall, cpu, thread = time.perf_counter(), time.process_time(), time.thread_time()
        try:
            return f(*args, **kwargs)
        finally:
            WALL[label] += time.perf_counter() - wall
            CPU[label] += time.process_time() - cpu
            THREAD[label] += time.thread_time() - thread

    return wrapped


def instrument() -> None:
    h: Any = harness
    h.path_legs = timed("set-up: plan the paths", harness.path_legs)
    h.PathNavigator = timed("set-up: PathNavigator", harness.PathNavigator)
    if hasattr(harness, "_Work"):  # the leg ends beside the physics, on their own thread
        work: Any = harness._Work
        work.run = timed("leg ends, all (from 512 robots beside the physics)", harness._Work.run)
        beside: Any = harness._Beside
        submit = beside.submit

        def waited(self: Any, *args: Any) -> Callable[[], Any]:
            return timed("main thread: the leg ends left, then the wait", submit(self, *args))

        beside.submit = waited
    rcx: Any = physics.RcxSimBatch
    rcx.__init__ = timed("set-up: RcxSimBatch (seeds, set-up draws)", physics.RcxSimBatch.__init__)
    rcx.step = timed("physics: step (all)", physics.RcxSimBatch.step)
    steer: Any = engine.SteererEngine
    steer.step = timed("engine: step (all)", engine.SteererEngine.step)
    steer.start = timed("engine: start", engine.SteererEngine.start)
    figures: Any = engine.FigureArrays
    figures.of = timed("engine: FigureArrays.of", engine.FigureArrays.of)
    nav: Any = navigation.PathNavigator
    nav.finished = timed("leg ends: PathNavigator.finished (MoveMentor)", navigation.PathNavigator.finished)
    nav.params = timed(
        "steering parameters (first legs, MoveMentor's moves)", navigation.PathNavigator.params
    )
    if hasattr(physics.RcxSimBatch, "_slip_noise"):  # an older physics, measured beside (PYTHONPATH)
        rcx._slip_noise = timed("physics: slip draws (Python)", rcx._slip_noise)
    for module, names, label in (
        (kernel, ("substeps", "substeps_parallel"), "physics: kernel, internal steps (+ slip draws)"),
        (kernel, ("drive",), "physics: kernel, motor outputs"),
        (lejon_kernel, ("step", "step_parallel"), "engine: lejon kernel"),
    ):
        for name in names:
            if hasattr(module, name):
                setattr(module, name, timed(label, getattr(module, name)))


def main(robots: int) -> None:
    profile = load_profile("didi")
    harness.simulate_batch(profile, [Translate(1.0)], [0])  # load the compiled kernels
    harness.simulate_batch(profile, [Translate(1.0)] * 1000, list(range(1000)))  # and the threaded ones
    print(f"code: {harness.__file__}")
    instrument()
    wall, cpu, main = time.perf_counter(), time.process_time(), time.thread_time()
    result = harness.simulate_batch(profile, [Translate(400.0, power=5)] * robots, list(range(robots)))
    wall, cpu, main = time.perf_counter() - wall, time.process_time() - cpu, time.thread_time() - main
    steps = int(result.steps.sum())
    threads = f"numba threads {numba.get_num_threads()}, layer {numba.threading_layer()}"
    print(
        f"{robots} robots, {steps} robot-time-bases in {wall:.3f} s: {steps / wall:,.0f} robot-time-bases/s "
        f"({threads}, CPU/wall {cpu / wall:.2f})"
    )
    print(f"| {'phase':50} | wall s | share | ns per robot-time-base | CPU s | its thread's CPU s |")
    print(f"| {'---':50} | --- | --- | --- | --- | --- |")
    for label in sorted(WALL):
        w = WALL[label]
        print(
            f"| {label:50} | {w:.3f} | {100 * w / wall:.1f} % | {w / steps * 1e9:,.0f} | {CPU[label]:.3f} "
            f"| {THREAD[label]:.3f} |"
        )
    print(f"| {'total':50} | {wall:.3f} | 100 % | {wall / steps * 1e9:,.0f} | {cpu:.3f} | {main:.3f} |")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 10_000)
