"""The in-process lockstep harness: steerer core and simulated RCX, no bus (DESIGN: the loop).

`simulate` runs exactly the loop the services run over zenoh, so the bus version must give the
same poses bit for bit. `simulate_paths` steps many robots at once, each on its own path, through
the same engine and physics, for the calibration and the evaluation; `simulate_batch` is its
one-figure-per-robot view. Both choose every leg and MoveMentor's moves with the same
`PathNavigator` the drive-model uses.
"""

from __future__ import annotations

import gc
import math
import operator
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field

import msgspec
import numpy as np

from lejon_bus.figures import ORIGIN, compose, relative
from lejon_bus.kinematics import FloatArray
from lejon_bus.navigation import Frame, Leg, PathNavigator, path_legs
from lejon_bus.odometry import OdometryMethod
from schemas.common import Pose, WheelPair
from schemas.figures import Figure
from schemas.profile import ControllerName, DriveParameters
from schemas.steer import SteeringParameters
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
    """Ground truth at the figure's end, relative to its start (seed 1.3.3)."""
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


@dataclass
class PathRuns:
    """N robots' paths, figure by figure; poses are global (the robot's start is the origin),
    (x cm, y cm, θ degrees). `truth_track`/`odometry_track` hold every time base of the robots
    asked for (`track`), for plots."""

    target: list[list[Pose]]
    truth: list[list[Pose]]
    odometry: list[list[Pose]]
    ticks: list[list[WheelPair]]
    steps: list[list[int]]
    corrections: list[list[int]]
    within: list[list[bool]]
    truth_track: dict[int, list[Pose]] = field(default_factory=dict)
    odometry_track: dict[int, list[Pose]] = field(default_factory=dict)


@contextmanager
def _no_cycle_collection() -> Iterator[None]:
    """Python's cyclic garbage collector paused (and restored as it was): a batch allocates a few
    objects per robot and leg (poses, legs, steering parameters, none of them in a cycle), and
    every full collection walks all of them again, 7 % of a batch of 10,000 here."""
    enabled = gc.isenabled()
    gc.disable()
    try:
        yield
    finally:
        if enabled:
            gc.enable()


def simulate_paths(
    profile: DriveParameters,
    paths: Sequence[Sequence[Figure]],
    seeds: Sequence[int],
    *,
    controller: ControllerName | None = None,
    noise: bool = True,
    correct: bool | None = None,
    frame: Frame = "path",
    track: Sequence[int] = (),
) -> PathRuns:
    """Robot i drives paths[i] with seed seeds[i], all in one lockstep batch: the same as
    `simulate` robot by robot. A robot whose leg ends starts its next one on the next sample."""
    with _no_cycle_collection():
        return _simulate_paths(profile, paths, seeds, controller, noise, correct, frame, track)


def _simulate_paths(
    profile: DriveParameters,
    paths: Sequence[Sequence[Figure]],
    seeds: Sequence[int],
    controller: ControllerName | None,
    noise: bool,
    correct: bool | None,
    frame: Frame,
    track: Sequence[int],
) -> PathRuns:
    n = len(paths)
    plans: dict[tuple[Figure, ...], list[list[Leg]]] = {}  # a batch often drives one path many times
    planned = []
    for path in paths:  # refuse a bad path before anything moves
        legs = plans.get(key := tuple(path))
        planned.append(legs if legs is not None else plans.setdefault(key, path_legs(path, profile)))
    sim = RcxSimBatch(sample_profile(profile, controller), seeds, noise)
    engine = SteererEngine(profile, n)
    chosen = make_controller(profile, controller)
    navigators = [
        PathNavigator(profile, path, correct=correct, frame=frame, planned=legs)
        for path, legs in zip(paths, planned, strict=True)
    ]
    steered: dict[tuple[int, Leg, Pose], SteeringParameters] = {}  # the same leg from the same pose
    engine.start(FigureArrays.of([_params(nav, steered) for nav in navigators]), chosen)
    runs = PathRuns(
        [[] for _ in range(n)],
        [[] for _ in range(n)],
        [[] for _ in range(n)],
        [[] for _ in range(n)],
        [[] for _ in range(n)],
        [[] for _ in range(n)],
        [[] for _ in range(n)],
    )
    for i in track:
        runs.truth_track[i], runs.odometry_track[i] = [Pose()], [Pose()]
    for i, legs in enumerate(planned):
        runs.target[i] = [figure_legs[-1].end for figure_legs in legs]
    active = np.ones(n, dtype=np.bool_)
    steps = np.zeros(n, dtype=np.int64)
    ticks = np.zeros((n, 2), dtype=np.int64)
    idle = np.zeros(n, dtype=np.int64)
    raw = sim.raw()
    while active.any():
        out = engine.step(raw, active)
        before = raw
        raw = sim.step(out.mode, out.power, out.stop_after, active)  # a robot whose path ended stands
        steps = steps + active
        still = (raw[:, 0] == before[:, 0]) & (raw[:, 1] == before[:, 1])  # not .all(axis=1): 20× slower
        idle = np.where(active & still, idle + 1, 0)
        for i in (i for i in track if active[i]):  # a robot whose path has ended is done
            runs.truth_track[i].append(_pose(sim.x[i], sim.y[i], sim.theta[i]))
            local = _pose(engine.pose.x[i], engine.pose.y[i], engine.pose.theta[i])
            runs.odometry_track[i].append(compose(navigators[i].pose, local))
        if (idle > STALL_TIME_BASES).any() or steps.max() > MAX_TIME_BASES:
            stuck = np.flatnonzero(active & ((idle > STALL_TIME_BASES) | (steps > MAX_TIME_BASES)))
            raise SimulationStuck(f"robots {stuck.tolist()}: the wheels stopped moving before the target")
        ended = np.flatnonzero(out.finished)
        if not len(ended):
            continue
        ticks[ended] += engine.travel[ended]
        restart: list[int] = []
        odo = zip(
            *(a[ended].tolist() for a in (engine.pose.x, engine.pose.y, engine.pose.theta)), strict=True
        )
        true = zip(*(a[ended].tolist() for a in (sim.x, sim.y, sim.theta)), strict=True)
        counts = zip(ticks[ended].tolist(), steps[ended].tolist(), strict=True)  # as Python numbers, at once
        for i, local_xyt, truth_xyt, (wheels, taken) in zip(ended.tolist(), odo, true, counts, strict=True):
            nav = navigators[i]
            end = nav.finished(_pose(*local_xyt))
            if end is not None:
                runs.truth[i].append(_pose(*truth_xyt))
                runs.odometry[i].append(end.pose)
                runs.ticks[i].append(WheelPair(*wheels))
                runs.steps[i].append(taken)
                runs.corrections[i].append(end.corrections)
                runs.within[i].append(end.within)
                steps[i], ticks[i] = 0, 0
            if nav.done:
                active[i] = False
            else:
                restart.append(i)
        if restart:
            rows = np.array(restart, dtype=np.int64)
            engine.start(FigureArrays.of([_params(navigators[i], steered) for i in restart]), chosen, rows)
    return runs


def _params(nav: PathNavigator, cache: dict[tuple[int, Leg, Pose], SteeringParameters]) -> SteeringParameters:
    """`nav.params()`, computed once for every robot that is to drive the same leg from the same
    pose (the first leg of a path driven by many robots): the steering is a function of them."""
    key = (nav.index, nav.current, nav.pose)
    params = cache.get(key)
    if params is None:
        params = cache[key] = nav.params()
    return params


def _pose(x: float, y: float, theta: float) -> Pose:
    return Pose(float(x), float(y), math.degrees(theta))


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
    correct: bool | None = None,
) -> BatchResult:
    """Robot i drives figures[i] with seed seeds[i]; the same as `simulate` robot by robot."""
    runs = simulate_paths(
        profile, [[f] for f in figures], seeds, controller=controller, noise=noise, correct=correct
    )
    # attrgetter's tuples: half the time of a list built per pose (10,000 robots: 27 vs 48 ms)
    xyt, wheels = operator.attrgetter("x_cm", "y_cm", "theta_deg"), operator.attrgetter("left", "right")
    truth = np.array([xyt(p) for r in runs.truth for p in r], dtype=np.float64).reshape(-1, 3)
    odo = np.array([xyt(p) for r in runs.odometry for p in r], dtype=np.float64).reshape(-1, 3)
    ticks = np.array([wheels(t) for r in runs.ticks for t in r], dtype=np.int64).reshape(-1, 2)
    steps = np.array([s for r in runs.steps for s in r], dtype=np.int64)
    return BatchResult(truth[:, 0], truth[:, 1], truth[:, 2], odo[:, 0], odo[:, 1], odo[:, 2], ticks, steps)
