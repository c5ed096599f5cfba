"""The compiled internal steps: slip draws fetched in blocks are the draws of one per time base."""

from __future__ import annotations

import numpy as np
import pytest

from lejon_bus.profile import load_profile
from services.rcx_sim import physics
from services.rcx_sim.physics import FORWARD, RcxSimBatch


def drive(steps: int) -> RcxSimBatch:
    batch = RcxSimBatch(load_profile("didi"), [3, 4, 5])
    mode = np.full((3, 2), FORWARD, dtype=np.int64)
    power = np.array([[5, 4], [3, 7], [1, 1]], dtype=np.int64)
    for _ in range(steps):
        batch.step(mode, power)
    return batch


@pytest.mark.parametrize("block", [1, 2, 7])
def test_that_the_slip_draws_do_not_depend_on_the_block_size(
    block: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    reference = drive(20)
    monkeypatch.setattr(physics, "NOISE_BLOCK", block)
    other = drive(20)
    for name in ("x", "y", "theta", "wheel", "counted", "speed"):
        assert np.array_equal(getattr(reference, name), getattr(other, name)), name
    assert (reference.raw() == other.raw()).all() and np.abs(reference.raw()).min() > 0


def test_that_a_memory_bound_on_the_draws_changes_nothing(monkeypatch: pytest.MonkeyPatch) -> None:
    reference = drive(5)
    monkeypatch.setattr(physics, "NOISE_BUFFER_FLOATS", 1)
    other = drive(5)
    assert np.array_equal(reference.x, other.x) and np.array_equal(reference.theta, other.theta)
