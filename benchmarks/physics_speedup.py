"""The numba physics against an older physics module, interleaved in one process (prints, asserts nothing).

    git show b94d3fc:services/rcx_sim/physics.py > /tmp/numpy_physics.py   # the numpy loop
    .venv/bin/python benchmarks/physics_speedup.py /tmp/numpy_physics.py

Same figures and seeds for both: one robot through `simulate` (TRANSLATE 2000 cm), batches of 100
and 10,000 through `simulate_batch` (TRANSLATE 400 cm); the best of a few runs each, alternated so
that both see the same load.
"""

from __future__ import annotations

import importlib.util
import inspect
import sys
import time
from collections.abc import Callable
from types import ModuleType
from typing import Any

import services.harness.batch as harness
import services.rcx_sim.core as core
from lejon_bus.profile import load_profile
from schemas.figures import Translate
from services.rcx_sim import physics

PROFILE = load_profile("didi")


def load(path: str) -> ModuleType:
    spec = importlib.util.spec_from_file_location("other_physics", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules["other_physics"] = module
    spec.loader.exec_module(module)
    return module


def use(module: ModuleType) -> None:
    batch: Any = module.RcxSimBatch
    if "moving" not in inspect.signature(batch.step).parameters:  # an older physics steps every robot

        class Adapted(batch):  # type: ignore[misc, valid-type]
            def step(self, mode: Any, power: Any, stop_after: Any = None, moving: Any = None) -> Any:
                return super().step(mode, power, stop_after)

        batch = Adapted
    harness.RcxSimBatch = batch  # type: ignore[misc]
    core.RcxSimBatch = batch  # type: ignore[misc]


def batch(robots: int, runs: int) -> float:
    best = 0.0
    for _ in range(runs):
        started = time.perf_counter()
        result = harness.simulate_batch(PROFILE, [Translate(400.0, power=5)] * robots, list(range(robots)))
        best = max(best, int(result.steps.sum()) / (time.perf_counter() - started))
    return best


def single(runs: int) -> float:
    best = 0.0
    for _ in range(runs):
        started = time.perf_counter()
        result = harness.simulate(PROFILE, [Translate(2000.0, power=5)], seed=1)
        best = max(best, result.steps / (time.perf_counter() - started))
    return best


def main(path: str) -> None:
    other = load(path)
    use(physics)
    batch(1, 1)  # load the compiled kernel
    cases: list[tuple[str, Callable[[], float]]] = [
        ("one robot (simulate)", lambda: single(3)),
        ("batch of 100", lambda: batch(100, 3)),
        ("batch of 10,000", lambda: batch(10_000, 2)),
    ]
    for name, measure in cases:
        rates = []
        for module in (other, physics, other, physics):
            use(module)
            rates.append(measure())
        before, after = max(rates[0::2]), max(rates[1::2])
        print(
            f"{name:22} other {before:>10,.0f}/s   this {after:>10,.0f}/s   x{after / before:.1f}", flush=True
        )


if __name__ == "__main__":
    main(sys.argv[1])
