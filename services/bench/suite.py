"""The benchmarks by name, each bounded in time, and the JSON object of a run.

A benchmark that fails or overruns its budget does not take the others with it: its key is null
in the JSON, the error goes to stderr and the run exits 1.
"""

from __future__ import annotations

import asyncio
import sys
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from typing import Any

import msgspec

from services.bench import batch, fleet, lockstep, loop, submit
from services.bench.common import load_average, machine


@dataclass(frozen=True)
class Benchmark:
    run: Callable[[Sequence[int]], Awaitable[Any]]
    budget_s: float
    """At default sizes this benchmark takes well under its budget; past it, it is abandoned."""
    sizes: str
    """What the sizes on the command line mean."""


async def _batch(sizes: Sequence[int]) -> Any:
    return await asyncio.to_thread(batch.run, sizes)


BENCHMARKS: dict[str, Benchmark] = {
    "loop": Benchmark(loop.run, 300.0, "samples per topology and time base"),
    "submit": Benchmark(submit.run, 120.0, "commands"),
    "lockstep": Benchmark(lockstep.run, 180.0, "time bases per topology"),
    "batch": Benchmark(_batch, 180.0, "robots per batch"),
    "fleet": Benchmark(fleet.run, 400.0, "fleet sizes to try"),
}


async def run(
    names: Sequence[str], sizes: Sequence[int], report: Callable[[str, Any], None]
) -> dict[str, Any]:
    """Run the named benchmarks in order; `report(name, figures)` as each ends. The JSON object."""
    out: dict[str, Any] = {"machine": machine()}
    for name in names:
        bench = BENCHMARKS[name]
        print(f"lejon bench: {name} (load average {load_average():.2f}) ...", file=sys.stderr, flush=True)
        try:
            async with asyncio.timeout(bench.budget_s):
                figures = await bench.run(sizes)
        except Exception as error:  # one failed benchmark is reported, the rest run
            message = (
                "over its budget" if isinstance(error, TimeoutError) else f"{type(error).__name__}: {error}"
            )
            print(f"lejon bench: {name} failed: {message}", file=sys.stderr, flush=True)
            out[name] = None
            continue
        out[name] = figures
        report(name, figures)
    return out


def to_json(result: dict[str, Any]) -> bytes:
    return msgspec.json.encode(result)
