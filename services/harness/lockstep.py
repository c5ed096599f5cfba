"""The in-process lockstep loop of one robot: steerer core and simulated RCX, no bus (DESIGN: the loop).

`simulate` runs exactly the loop the services run over zenoh, so the bus version must give the
same poses bit for bit. It chooses every leg and MoveMentor's moves with the same
`PathNavigator` the drive-model uses; `batch` steps many robots through the same engine.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import msgspec

from lejon_bus.figures import ORIGIN, compose, relative
from lejon_bus.navigation import PathNavigator, path_legs
from lejon_bus.odometry import OdometryMethod
from schemas.common import Pose, WheelPair
from schemas.figures import Figure, Frame
from schemas.profile import ControllerName, DriveParameters
from services.rcx_sim.core import RcxSimCore
from services.steerer.core import SteererCore

MAX_TIME_BASES = 100_000
"""A figure that has not finished after this many time bases is a failure, not a hang."""
STALL_TIME_BASES = 100
"""A figure whose wheels have not moved for this many time bases is stuck (a level that cannot
move the robot, e.g. NXT power 0)."""


def sample_profile(profile: DriveParameters, controller: ControllerName | None) -> DriveParameters:
    """The profile the simulated robot runs with: under `lejon2006` a sample lasts time_base_ms +
    `[steerer2006] timer_overhead_ms` (the LeJOS Timer sleeps its delay after each `timedOut`);
    the steerer keeps the profile as it is (its velocity vector, ticks per time base)."""
    overhead = profile.steerer2006.timer_overhead_ms
    if (controller or profile.controller) != "lejon2006" or overhead == 0:
        return profile
    return msgspec.structs.replace(profile, time_base_ms=profile.time_base_ms + overhead)


class SimulationStuck(RuntimeError):
    """A figure stalled or did not finish within MAX_TIME_BASES."""


@dataclass(frozen=True)
class FigureResult:
    truth: Pose
    """Ground truth at the figure's end, relative to its start (the 2006 report's 1.3.3)."""
    odometry: Pose
    """The odometric pose at the figure's end, relative to its start."""
    ticks: WheelPair
    steps: int
    """Time bases from the figure's first sample to its end, MoveMentor's moves included."""
    sim_time_s: float
    corrections: int = 0


@dataclass(frozen=True)
class SimulationResult:
    figures: list[FigureResult]
    truth: Pose
    """Global ground truth at the end of the path."""
    odometry: Pose
    """Global odometric pose: the local poses composed (the path frame)."""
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
    correct: bool | None = None,
    frame: Frame = "path",
    stream: int = 0,
) -> SimulationResult:
    """Drive a path of figures on one simulated robot, in lockstep (the loop protocol); `stream`
    > 0: the same robot on other slip noise (RcxSimBatch)."""
    path_legs(figures, profile)  # refuse a bad path before anything moves
    robot = sample_profile(profile, controller)
    sim = RcxSimCore(robot, seed, noise, stream=stream)
    steerer = SteererCore(profile, controller, odometry)
    navigator = PathNavigator(profile, figures, correct=correct, frame=frame)
    seconds = robot.time_base_ms / 1000.0
    sample = sim.sample()
    results: list[FigureResult] = []
    figure_local, truth_start = ORIGIN, sim.truth().pose
    left = right = steps = 0
    while not navigator.done:
        i = navigator.index
        steerer.setup("sim", i, navigator.params())
        steerer.move()
        still = 0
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
        left, right = left + done.ticks.left, right + done.ticks.right
        end = navigator.finished(done.pose)
        figure_local = compose(figure_local, done.pose)  # as the drive-model composes the legs
        if end is None:
            continue
        truth = sim.truth().pose
        results.append(
            FigureResult(
                relative(truth_start, truth),
                figure_local,
                WheelPair(left, right),
                steps,
                steps * seconds,
                end.corrections,
            )
        )
        figure_local, truth_start = ORIGIN, truth
        left = right = steps = 0
    total = sum(r.steps for r in results)
    ticks_sum = WheelPair(sum(r.ticks.left for r in results), sum(r.ticks.right for r in results))
    return SimulationResult(results, sim.truth().pose, navigator.pose, ticks_sum, total, total * seconds)
