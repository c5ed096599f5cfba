"""SteererCore.rebase: a restarted RCX counts from 0 again; a running figure counts on from there."""

from lejon_bus.figures import plan
from lejon_bus.profile import load_profile
from schemas.figures import Translate
from schemas.rcx import SensorSample
from services.steerer.core import SteererCore

DIDI = load_profile("didi")


def test_a_new_baseline_mid_figure_adds_no_phantom_ticks() -> None:
    steerer = SteererCore(DIDI)  # DIDI's sensors count backward
    steerer.setup("c", 0, plan(Translate(100.0), DIDI))
    steerer.move()
    steerer.on_sample(SensorSample(500, 50_000.0, -3000, -3000, epoch=1))
    step = steerer.on_sample(SensorSample(501, 50_100.0, -3006, -3005, epoch=1))
    assert step.odometry is not None and (step.odometry.ticks.left, step.odometry.ticks.right) == (6, 5)
    restarted = SensorSample(0, 0.0, 0, 0, epoch=2)
    steerer.rebase(restarted)
    step = steerer.on_sample(restarted)
    assert step.odometry is not None and (step.odometry.ticks.left, step.odometry.ticks.right) == (6, 5)
    step = steerer.on_sample(SensorSample(1, 100.0, -6, -6, epoch=2))
    assert step.odometry is not None and (step.odometry.ticks.left, step.odometry.ticks.right) == (12, 11)
