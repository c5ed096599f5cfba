"""The in-process lockstep harness: steerer core and simulated RCX, no bus (DESIGN: the loop).

`simulate` runs exactly the loop the services run over zenoh, so the bus version must give the
same poses bit for bit. `simulate_batch` steps many robots at once (one figure each) through the
same engine and physics, for the calibration and the evaluation.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from lejon_bus.figures import compose, plan, relative
from lejon_bus.kinematics import FloatArray
from lejon_bus.odometry import OdometryMethod
from schemas.common import Pose, WheelPair
from schemas.figures import Figure
from schemas.profile import ControllerName, DriveParameters
from services.rcx_sim.core import RcxSimCore
from services.rcx_sim.physics import IntArray, RcxSimBatch
from services.steerer.controllers import make_controller
from services.steerer.core import SteererCore
from services.steerer.engine import FigureArrays, SteererEngine

MAX_TIME_BASES = 100_000
"""A figure that has not finished after this many time bases is a failure, not a hang."""
STALL_TIME_BASES = 100
"""A figure whose wheels have not moved for this many time bases is stuck (a level that cannot
move the robot, e.g. NXT power 0)."""


class SimulationStuck(RuntimeError):
    """A figure stalled or did not finish within MAX_TIME_BASES."""


@dataclass(frozen=True)
class FigureResult:
    truth: Pose
    """Ground truth at the figure's end, relative to its start (seed 1.3.3)."""
    odometry: Pose
    """The steerer's local pose at the figure's end."""
    ticks: WheelPair
    steps: int
    """Time bases from the figure's first sample to its end."""
    sim_time_s: float


@dataclass(frozen=True)
class SimulationResult:
    figures: list[FigureResult]
    truth: Pose
    """Global ground truth at the end of the path."""
    odometry: Pose
    """Global odometric pose: the local poses composed."""
    ticks: WheelPair
    steps: int
    sim_time_s: float


def simulate(
    profile: DriveParameters,
    figures: Sequence[Figure],
    *,
    controller: ControllerName | None = None,
    seed: int = 0,
    noise: bool = True,
    odometry: OdometryMethod = OdometryMethod.ARC,
) -> SimulationResult:
    """Drive a path of figures on one simulated robot, in lockstep (the loop protocol)."""
    sim = RcxSimCore(profile, seed, noise)
    steerer = SteererCore(profile, controller, odometry)
    plans = [plan(f, profile, f"figures[{i}]") for i, f in enumerate(figures)]
    seconds = profile.time_base_ms / 1000.0
    sample = sim.sample()
    results: list[FigureResult] = []
    odo_global = Pose()
    left = right = 0
    for i, params in enumerate(plans):
        start_truth = sim.truth().pose
        steerer.setup("sim", i, params)
        steerer.move()
        steps = still = 0
        ticks = None
        while True:
            step = steerer.on_sample(sample)
            sample = sim.step(step.command)
            steps += 1
            if step.finished:
                break
            moved = step.odometry is None or step.odometry.ticks != ticks
            ticks = step.odometry.ticks if step.odometry else None
            still = 0 if moved else still + 1
            if still > STALL_TIME_BASES:
                raise SimulationStuck(f"figures[{i}]: the wheels stopped moving before the target ticks")
            if steps > MAX_TIME_BASES:
                raise SimulationStuck(f"figures[{i}]: not finished after {MAX_TIME_BASES} time bases")
        done = step.finished
        truth = relative(start_truth, sim.truth().pose)
        results.append(FigureResult(truth, done.pose, done.ticks, steps, steps * seconds))
        odo_global = compose(odo_global, done.pose)
        left, right = left + done.ticks.left, right + done.ticks.right
    total = sum(r.steps for r in results)
    return SimulationResult(
        results, sim.truth().pose, odo_global, WheelPair(left, right), total, total * seconds
    )


@dataclass(frozen=True)
class BatchResult:
    """End poses of N robots, one figure each, relative to the start; θ in degrees."""

    truth_x: FloatArray
    truth_y: FloatArray
    truth_theta_deg: FloatArray
    odo_x: FloatArray
    odo_y: FloatArray
    odo_theta_deg: FloatArray
    ticks: IntArray
    steps: IntArray


def simulate_batch(
    profile: DriveParameters,
    figures: Sequence[Figure],
    seeds: Sequence[int],
    *,
    controller: ControllerName | None = None,
    noise: bool = True,
) -> BatchResult:
    """Robot i drives figures[i] with seed seeds[i]; the same as `simulate` robot by robot."""
    n = len(figures)
    sim = RcxSimBatch(profile, seeds, noise)
    engine = SteererEngine(profile, n)
    engine.start(FigureArrays.of([plan(f, profile) for f in figures]), make_controller(profile, controller))
    done = np.zeros(n, dtype=np.bool_)
    truth = np.zeros((3, n))
    steps = np.zeros(n, dtype=np.int64)
    raw = sim.raw()
    while not done.all():
        out = engine.step(raw, ~done)
        raw = sim.step(out.mode, out.power, out.stop_after)
        steps = np.where(done, steps, steps + 1)
        truth = np.where(out.finished, np.stack([sim.x, sim.y, sim.theta]), truth)
        done = done | out.finished
        if steps.max() > MAX_TIME_BASES:
            raise SimulationStuck(f"robots {np.flatnonzero(~done).tolist()}: not finished")
    return BatchResult(
        truth[0],
        truth[1],
        np.degrees(truth[2]),
        engine.pose.x.copy(),
        engine.pose.y.copy(),
        np.degrees(engine.pose.theta),
        engine.travel.copy(),
        steps,
    )
