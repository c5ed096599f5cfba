"""The compiled internal steps draw each robot's slip from its own generator: NumPy's numbers."""

from __future__ import annotations

import numpy as np
import pytest

from lejon_bus.profile import load_profile
from services import kernel_threads
from services.codes import FORWARD
from services.rcx_sim import normals
from services.rcx_sim.physics import RcxSimBatch


def generators(seeds: list[int]) -> list[np.random.Generator]:
    return [np.random.default_rng(np.random.SeedSequence(seed)) for seed in seeds]


def test_that_the_compiled_normals_are_numpys_to_the_bit() -> None:
    seeds = [0, 1, 7, 12345, 2**32 + 5, 2**63]
    state = normals.states(generators(seeds))
    drawn = np.empty((len(seeds), 20_000))
    normals.fill(state, drawn)
    expected = np.array([rng.standard_normal(20_000) for rng in generators(seeds)])
    assert np.array_equal(drawn, expected)
    r = float(normals._R)
    assert (np.abs(expected) > r).sum() > 10  # the ziggurat's tail was drawn too (P ≈ 2.6e-4 a draw)
    # the generators left behind are where the compiled streams are
    after = generators(seeds)
    for rng in after:
        rng.standard_normal(20_000)
    assert np.array_equal(state, normals.states(after))


def test_that_the_physics_draws_two_normals_per_internal_step_after_the_set_up() -> None:
    profile = load_profile("didi")
    seeds = [3, 4, 5]
    batch = RcxSimBatch(profile, seeds)
    mode = np.full((3, 2), FORWARD, dtype=np.int64)
    power = np.array([[5, 4], [3, 7], [1, 1]], dtype=np.int64)
    for _ in range(7):
        batch.step(mode, power)
    rngs = generators(seeds)
    for rng in rngs:  # the robot's own set-up draws (gains, diameter, axle; play and phase)
        rng.standard_normal(4)
        rng.uniform(size=4)
        rng.standard_normal(7 * batch.substeps * 2)
    assert np.array_equal(batch.rng_state, normals.states(rngs))
    assert np.abs(batch.raw()).min() > 0


def test_that_robot_i_of_a_threaded_batch_is_the_lone_robot(monkeypatch: pytest.MonkeyPatch) -> None:
    profile = load_profile("didi")
    seeds = list(range(40))
    mode = np.full((40, 2), FORWARD, dtype=np.int64)
    power = np.tile(np.array([[5, 4], [7, 7], [2, 3], [6, 1]], dtype=np.int64), (10, 1))
    threaded = RcxSimBatch(profile, seeds)
    assert threaded.n < kernel_threads.PARALLEL_ROBOTS
    monkeypatch.setattr(kernel_threads, "PARALLEL_ROBOTS", 1)  # the threaded kernel from one robot on
    for _ in range(15):
        threaded.step(mode, power)
    monkeypatch.undo()
    for i in (0, 17, 39):
        lone = RcxSimBatch(profile, [seeds[i]])
        for _ in range(15):
            lone.step(mode[i : i + 1], power[i : i + 1])
        assert (lone.x[0], lone.y[0], lone.theta[0]) == (threaded.x[i], threaded.y[i], threaded.theta[i])
        assert (lone.raw()[0] == threaded.raw()[i]).all()


def test_that_the_seeding_is_numpys_for_every_kind_of_seed() -> None:
    seeds = [
        0,
        1,
        2,
        99,
        2**31,
        2**32 - 1,
        2**32,
        2**63,
        2**64 - 1,
        2**64,
        2**96 + 7,
        2**128 - 1,
        2**128,
        2**200,
    ]
    seeds += [np.int64(5), np.uint64(2**63 + 1)]  # type: ignore[list-item]
    assert np.array_equal(normals.seeded(seeds), normals.states(generators(seeds)))
    uniform = np.empty((len(seeds), 3))
    normals.fill_uniform(normals.seeded(seeds), uniform)
    assert np.array_equal(uniform, [rng.uniform(size=3) for rng in generators(seeds)])


@pytest.mark.parametrize("seed", [-1, 1.5])
def test_that_a_bad_seed_is_refused_as_numpy_refuses_it(seed: float) -> None:
    with pytest.raises((ValueError, TypeError)):
        normals.seeded([seed])  # type: ignore[list-item]


def test_that_a_robot_not_moving_stands_and_the_others_do_not_notice() -> None:
    profile = load_profile("didi")
    mode = np.full((3, 2), FORWARD, dtype=np.int64)
    power = np.array([[5, 4], [3, 7], [1, 1]], dtype=np.int64)
    every, some = RcxSimBatch(profile, [3, 4, 5]), RcxSimBatch(profile, [3, 4, 5])
    before = (some.x.copy(), some.raw(), some.rng_state.copy())
    moving = np.array([True, False, True])
    for _ in range(6):
        every.step(mode, power)
        some.step(mode, power, None, moving)
    assert some.x[1] == before[0][1] and (some.raw()[1] == before[1][1]).all()
    assert (some.rng_state[1] == before[2][1]).all()
    for i in (0, 2):
        assert (some.x[i], some.theta[i]) == (every.x[i], every.theta[i])
        assert (some.raw()[i] == every.raw()[i]).all() and (some.rng_state[i] == every.rng_state[i]).all()


def test_that_the_threaded_kernels_are_cached_apart_from_the_plain_ones() -> None:
    from services.rcx_sim import kernel
    from services.steerer.controllers import lejon_kernel

    for plain, threaded in (
        (kernel.substeps, kernel.substeps_parallel),
        (lejon_kernel.step, lejon_kernel.step_parallel),
    ):
        plain_func, threaded_func = plain.py_func, threaded.py_func  # type: ignore[attr-defined]
        assert threaded_func.__qualname__ == plain_func.__qualname__ + "_parallel"
        assert threaded.targetoptions["parallel"] and not plain.targetoptions.get("parallel")  # type: ignore[attr-defined]
