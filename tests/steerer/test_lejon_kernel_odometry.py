"""The `lejon` controller's compiled sample keeps its own scalar copy of the odometry
(services/steerer/controllers/lejon_kernel.py); it must be `lejon_bus.odometry`'s to the bit, as the other
controllers' engine computes it, or a fix to one would leave the other wrong. Both engines are fed
the same raw counts, sample by sample, and their poses compared exactly."""

from __future__ import annotations

import msgspec
import numpy as np
import pytest

from lejon_bus.figures import plan
from lejon_bus.odometry import OdometryMethod
from lejon_bus.profile import load_profile
from schemas.figures import Translate
from schemas.profile import DriveParameters
from services.steerer.controllers.drift import make_controller
from services.steerer.engine import FigureArrays, SteererEngine


def corrected(profile: DriveParameters) -> DriveParameters:
    """Per-wheel scales ≠ 1 (a UMBmark's): the left wheel 0.4 % smaller, the right 0.4 % larger."""
    d = profile.wheel_diameter_cm
    return msgspec.structs.replace(
        profile, wheel_diameter_left_cm=d * (1.0 - 0.004), wheel_diameter_right_cm=d * (1.0 + 0.004)
    )


PROFILES = {"didi-corrected": corrected(load_profile("didi")), "nxt": load_profile("nxt")}
SAMPLES = 60
ROBOTS = 4


@pytest.mark.parametrize("method", list(OdometryMethod), ids=lambda m: m.name.lower())
@pytest.mark.parametrize("name", PROFILES)
def test_the_lejon_kernels_odometry_is_lejon_bus_odometrys_to_the_bit(
    name: str, method: OdometryMethod
) -> None:
    profile = PROFILES[name]
    figure = FigureArrays.of([plan(Translate(5000.0), profile)] * ROBOTS)  # far: no wheel stops
    engines = []
    for controller in ("lejon", "open-loop"):
        engine = SteererEngine(profile, ROBOTS, method)
        engine.start(figure, make_controller(profile, controller))
        engines.append(engine)
    rng = np.random.default_rng(7)
    sign = -1 if profile.sensors_count_backward else 1
    # each wheel 0..12 ticks a sample, the two wheels unequal: the robot turns both ways
    raw = sign * np.cumsum(rng.integers(0, 13, size=(SAMPLES, ROBOTS, 2)), axis=0)
    every = np.ones(ROBOTS, dtype=np.bool_)
    for counts in raw:
        for engine in engines:
            engine.step(counts.astype(np.int64), every)
        lejon, other = (e.pose for e in engines)
        assert lejon.x.tolist() == other.x.tolist()
        assert lejon.y.tolist() == other.y.tolist()
        assert lejon.theta.tolist() == other.theta.tolist()
    assert np.all(np.abs(engines[0].pose.theta) > 1e-3)  # the wheels' differences turned each robot
    assert np.all(np.hypot(engines[0].pose.x, engines[0].pose.y) > 10.0)  # and it went some way
