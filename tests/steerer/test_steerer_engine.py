"""SteererEngine's figure arrays: a robot's row read back is the steering parameters it was given
(the DDD drive computes its levels from that row)."""

from __future__ import annotations

import msgspec

from lejon_bus.figures import plan
from lejon_bus.profile import load_profile
from schemas.figures import Curve, Rotate, Translate
from services.steerer.engine import FigureArrays, _params_row

DIDI = load_profile("didi")
CORRECTED = msgspec.structs.replace(
    DIDI,
    wheel_diameter_left_cm=DIDI.wheel_diameter_cm * 0.996,
    wheel_diameter_right_cm=DIDI.wheel_diameter_cm * 1.004,
)
"""Per-wheel scales ≠ 1: each wheel its own ticks and a non-zero drift setpoint."""


def test_a_robots_row_reads_back_as_its_steering_parameters() -> None:
    params = [
        plan(figure, profile)
        for figure, profile in [
            (Curve(30.0, -120.0), DIDI),
            (Rotate(45.0), DIDI),
            (Translate(-80.0), CORRECTED),
            (Curve(60.0, 200.0), CORRECTED),
        ]
    ]
    arrays = FigureArrays.of(params)
    rows = [_params_row(arrays, i) for i in range(len(params))]
    assert rows == [msgspec.structs.replace(p, reference=None) for p in params]
    # the cases differ where a swapped or repeated wheel would show
    assert all(p.target_ticks.left != p.target_ticks.right for p in params[::3])
    assert params[0].power.left != params[0].power.right
    assert params[1].direction.left != params[1].direction.right
    assert params[2].drift_setpoint != 0.0
