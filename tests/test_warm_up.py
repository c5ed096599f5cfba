"""`warm_up` compiles every kernel the services call, for the argument types they pass: after it,
the services driving any figure on any shipped profile compile nothing more (a compile inside a
realtime run is a stalled steerer). The cold-cache realtime demo is tests/e2e/test_e2e_cold_start.py."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest
from numba.core.dispatcher import Dispatcher

from lejon_bus.profile import load_profile
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from services.harness import demo
from services.harness.lockstep import simulate
from services.rcx_sim import kernel, normals
from services.steerer.controllers import lejon_kernel
from services.warm_up import warm_up

SUBSTEPS = "services.rcx_sim.kernel.substeps"
LEJON_STEP = "services.steerer.controllers.lejon_kernel.step"

PATH: list[Figure] = [
    Translate(30.0),
    Curve(20.0, 90.0, power=6),  # left: a right curve on the DDD (hilde) does not end under lejon
    Rotate(120.0),
    Translate(-15.0, correct=False),
    Goto(10.0, 25.0, 45.0),
]


def signatures() -> dict[str, list[Any]]:
    """Every single-thread kernel's compiled signatures (the threaded ones run from 512 robots)."""
    found = {
        f"{module.__name__}.{name}": list(obj.signatures)
        for module in (kernel, normals, lejon_kernel)
        for name, obj in vars(module).items()
        if isinstance(obj, Dispatcher) and not name.endswith("_parallel")
    }
    assert {SUBSTEPS, LEJON_STEP} <= found.keys()
    return found


@pytest.mark.parametrize("name", ["didi", "didi2006", "hilde", "nxt"])
def test_after_the_warm_up_any_path_compiles_nothing(name: str) -> None:
    profile = load_profile(name)
    warm_up(profile)
    compiled = signatures()
    assert compiled[SUBSTEPS] and compiled[LEJON_STEP]
    for noise, stream in ((True, 0), (False, 0), (True, 2)):
        result = simulate(profile, PATH, controller="lejon", seed=5, noise=noise, stream=stream)
        assert len(result.figures) == len(PATH)
    simulate(profile, PATH[:2], controller="lejon2006", seed=1)
    assert signatures() == compiled


def test_after_the_warm_up_the_services_on_the_bus_compile_nothing() -> None:
    warm_up(load_profile("didi"))
    compiled = signatures()
    run = asyncio.run(demo.run_demo(lockstep=True, seed=3, timeout=60.0))
    assert [row.end for row in run.rows] == ["finished"] * len(demo.COURSE)
    assert signatures() == compiled
