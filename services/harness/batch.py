"""Batches in process: many robots at once, each on its own path, no bus.

`simulate_paths` steps N robots through the same engine and physics as `lockstep.simulate` does
one, for the calibration and the evaluation; `simulate_batch` is its one-figure-per-robot view.
Both choose every leg and MoveMentor's moves with the same `PathNavigator` the drive-model uses,
so robot i of a batch ends where `simulate` ends it, to the bit.
"""

from __future__ import annotations

import gc
import math
import operator
import threading
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np

from lejon_bus.figures import compose
from lejon_bus.kinematics import FloatArray
from lejon_bus.navigation import FigureEnd, Leg, PathNavigator, path_legs
from schemas.common import Pose, WheelPair
from schemas.figures import Figure, Frame
from schemas.profile import ControllerName, DriveParameters
from schemas.steer import SteeringParameters
from services import kernel_threads
from services.codes import IntArray
from services.harness.lockstep import MAX_TIME_BASES, STALL_TIME_BASES, SimulationStuck, sample_profile
from services.rcx_sim.physics import RcxSimBatch
from services.steerer.controllers.drift import make_controller
from services.steerer.engine import FigureArrays, SteererEngine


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
        planned, ends, truth_track, odometry_track = _simulate_paths(
            profile, paths, seeds, controller, noise, correct, frame, track
        )
        n = len(paths)
        runs = PathRuns(
            [[figure_legs[-1].end for figure_legs in legs] for legs in planned],
            [[] for _ in range(n)],
            [[] for _ in range(n)],
            [[] for _ in range(n)],
            [[] for _ in range(n)],
            [[] for _ in range(n)],
            [[] for _ in range(n)],
            truth_track,
            odometry_track,
        )
        robot, _, truth, ticks, steps = ends.order()
        true = zip(*truth.tolist(), strict=True)
        counts = zip(ticks.tolist(), steps.tolist(), strict=True)
        each = zip(robot.tolist(), true, ends.odometry, ends.corrections, ends.within, counts, strict=True)
        for i, xyt, odometry, corrections, within, (wheels, taken) in each:
            runs.truth[i].append(_pose(*xyt))
            runs.odometry[i].append(odometry)
            runs.ticks[i].append(WheelPair(*wheels))
            runs.steps[i].append(taken)
            runs.corrections[i].append(corrections)
            runs.within[i].append(within)
        return runs


@dataclass
class _Ends:
    """Every figure end of a batch, in the order they happened: robot, truth and odometry (global,
    θ of the truth in radians), ticks, steps, MoveMentor's corrections and `within`. Kept flat so
    that a batch pays per figure end a few list appends, not a pose object per field."""

    robot: list[IntArray] = field(default_factory=list)
    truth: list[FloatArray] = field(default_factory=list)
    """(3, k) per sample: x, y, θ in radians."""
    ticks: list[IntArray] = field(default_factory=list)
    steps: list[IntArray] = field(default_factory=list)
    odometry: list[Pose] = field(default_factory=list)
    corrections: list[int] = field(default_factory=list)
    within: list[bool] = field(default_factory=list)

    def order(self) -> tuple[IntArray, IntArray, FloatArray, IntArray, IntArray]:
        """(the robot of each end, the permutation that sorts them by robot in time order within
        each, truth (3, k), ticks (k, 2), steps (k,)), all in the order the ends happened."""
        robot = np.concatenate(self.robot) if self.robot else np.zeros(0, dtype=np.int64)
        truth = np.concatenate(self.truth, axis=1) if self.truth else np.zeros((3, 0))
        ticks = np.concatenate(self.ticks) if self.ticks else np.zeros((0, 2), dtype=np.int64)
        steps = np.concatenate(self.steps) if self.steps else np.zeros(0, dtype=np.int64)
        return robot, np.argsort(robot, kind="stable"), truth, ticks, steps


@dataclass(frozen=True)
class _LegEnds:
    """What the navigators made of a sample's leg ends (`_leg_ends`)."""

    figure_ends: list[tuple[int, FigureEnd]]
    restart: list[int]
    """Robots that drive on: a next leg, a MoveMentor move or the next figure."""
    done: list[int]
    """Robots whose path has ended."""
    figure: FigureArrays | None
    """The restarted robots' steering parameters, in `restart`'s order."""


class _Work:
    """A sample's leg ends: each ended robot's navigator told where its leg ended (`local`: x, y
    cm, θ radians), and the steering parameters of what it drives next. `run` takes the robots
    one at a time, from as many threads as call it (at most two: the thread beside the physics,
    then the main thread for what is left when the physics is done, so that it never waits for a
    thread that the machine has not yet given a core); touches the navigators and `steered` only,
    each robot's navigator from one thread. `result` puts them in the robots' order."""

    def __init__(
        self,
        navigators: Sequence[PathNavigator],
        ended: list[int],
        local: list[tuple[float, float, float]],
        steered: dict[tuple[int, Leg, Pose], SteeringParameters],
    ) -> None:
        self.navigators, self.ended, self.local, self.steered = navigators, ended, local, steered
        self.ends: list[FigureEnd | None] = [None] * len(ended)
        self.params: list[SteeringParameters | None] = [None] * len(ended)
        self.errors: dict[int, tuple[int, Exception]] = {}
        """Slot → (0: raised by `finished`, 1: by the steering parameters; the exception)."""
        self._rows = iter(range(len(ended)))
        self._lock = threading.Lock()

    def run(self) -> None:
        while True:
            with self._lock:
                j = next(self._rows, None)
            if j is None:
                return
            nav, stage = self.navigators[self.ended[j]], 0
            try:
                self.ends[j] = nav.finished(_pose(*self.local[j]))
                stage = 1
                if not nav.done:
                    self.params[j] = _params(nav, self.steered)
            except Exception as error:  # raised by `result`, in the robots' order
                self.errors[j] = (stage, error)

    def result(self) -> _LegEnds:
        """What `_simulate_paths` does with the leg ends, as one thread in the robots' order
        would have made it: every `finished` first (its first error), then the steering
        parameters of the robots that drive on (their first error)."""
        if self.errors:
            raise min(self.errors.items(), key=lambda e: (e[1][0], e[0]))[1][1]
        figure_ends: list[tuple[int, FigureEnd]] = []
        restart: list[int] = []
        params: list[SteeringParameters] = []
        done: list[int] = []
        for i, end, p in zip(self.ended, self.ends, self.params, strict=True):
            if end is not None:
                figure_ends.append((i, end))
            if p is None:
                done.append(i)
            else:
                restart.append(i)
                params.append(p)
        return _LegEnds(figure_ends, restart, done, FigureArrays.of(params) if params else None)


class _Beside:
    """Runs a sample's leg ends (`_Work`, Python) on a thread beside the physics' internal steps
    (compiled, without the GIL), which the main thread runs meanwhile; the main thread then
    takes the robots the thread has not got to. The two touch different objects and the main
    thread has all leg ends done before the next sample, so the results are those of one thread
    doing one after the other. One robot, or a batch too small for the threaded kernels, runs
    them in line (`pool` None)."""

    def __init__(self, threaded: bool) -> None:
        self.pool = ThreadPoolExecutor(1, thread_name_prefix="leg-ends") if threaded else None

    def __enter__(self) -> _Beside:
        return self

    def __exit__(self, *_: object) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=True, cancel_futures=True)

    def submit(
        self,
        navigators: Sequence[PathNavigator],
        ended: list[int],
        local: list[tuple[float, float, float]],
        steered: dict[tuple[int, Leg, Pose], SteeringParameters],
    ) -> Callable[[], _LegEnds]:
        """Start the leg ends; the callable returned finishes them and gives their result."""
        work = _Work(navigators, ended, local, steered)
        if self.pool is None:
            work.run()
            return work.result
        future = self.pool.submit(work.run)

        def finish() -> _LegEnds:
            work.run()  # the robots the thread has not started
            future.result()  # the one it is on
            return work.result()

        return finish


def _simulate_paths(
    profile: DriveParameters,
    paths: Sequence[Sequence[Figure]],
    seeds: Sequence[int],
    controller: ControllerName | None,
    noise: bool,
    correct: bool | None,
    frame: Frame,
    track: Sequence[int],
) -> tuple[list[list[list[Leg]]], _Ends, dict[int, list[Pose]], dict[int, list[Pose]]]:
    """The batch's lockstep loop: (each robot's planned legs, its figure ends, the tracks asked for)."""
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
    ends = _Ends()
    truth_track: dict[int, list[Pose]] = {i: [Pose()] for i in track}
    odometry_track: dict[int, list[Pose]] = {i: [Pose()] for i in track}
    active = np.ones(n, dtype=np.bool_)
    steps = np.zeros(n, dtype=np.int64)
    ticks = np.zeros((n, 2), dtype=np.int64)
    idle = np.zeros(n, dtype=np.int64)
    still = np.empty(n, dtype=np.bool_)
    raw = sim.raw()
    with _Beside(n >= kernel_threads.PARALLEL_ROBOTS) as beside:
        while active.any():
            out = engine.step(raw, active)
            ended = np.flatnonzero(out.finished)
            for i in (i for i in track if active[i]):  # a robot whose path has ended is done
                local = _pose(engine.pose.x[i], engine.pose.y[i], engine.pose.theta[i])
                odometry_track[i].append(compose(navigators[i].pose, local))
            if len(ended):
                ticks[ended] += engine.travel[ended]
                odo = zip(
                    *(a[ended].tolist() for a in (engine.pose.x, engine.pose.y, engine.pose.theta)),
                    strict=True,
                )
                leg_ends = beside.submit(navigators, ended.tolist(), list(odo), steered)
            before = raw
            raw = sim.step(out.mode, out.power, out.stop_after, active)  # a robot whose path ended stands
            steps += active
            np.equal(raw[:, 0], before[:, 0], out=still)  # not .all(axis=1): 20× slower
            still &= raw[:, 1] == before[:, 1]
            still &= active
            idle += 1
            idle *= still  # idle + 1 where still, else 0
            for i in (i for i in track if active[i]):
                truth_track[i].append(_pose(sim.x[i], sim.y[i], sim.theta[i]))
            if (idle > STALL_TIME_BASES).any() or steps.max() > MAX_TIME_BASES:
                stuck = np.flatnonzero(active & ((idle > STALL_TIME_BASES) | (steps > MAX_TIME_BASES)))
                raise SimulationStuck(f"robots {stuck.tolist()}: the wheels stopped moving before the target")
            if not len(ended):
                continue
            result = leg_ends()
            if result.figure_ends:
                rows = np.array([i for i, _ in result.figure_ends], dtype=np.int64)
                ends.robot.append(rows)
                ends.truth.append(np.stack([sim.x[rows], sim.y[rows], sim.theta[rows]]))
                ends.ticks.append(ticks[rows])
                ends.steps.append(steps[rows])
                for _, end in result.figure_ends:
                    ends.odometry.append(end.pose)
                    ends.corrections.append(end.corrections)
                    ends.within.append(end.within)
                steps[rows], ticks[rows] = 0, 0
            if result.done:
                active[result.done] = False
            if result.figure is not None:
                engine.start(result.figure, chosen, np.array(result.restart, dtype=np.int64))
    return planned, ends, truth_track, odometry_track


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
    with _no_cycle_collection():
        _, ends, _, _ = _simulate_paths(
            profile, [[f] for f in figures], seeds, controller, noise, correct, "path", ()
        )
    _, order, truth, ticks, steps = ends.order()  # one figure end per robot
    # attrgetter's tuples: half the time of a list built per pose (10,000 robots: 27 vs 48 ms)
    xyt = operator.attrgetter("x_cm", "y_cm", "theta_deg")
    odo = np.array([xyt(p) for p in ends.odometry], dtype=np.float64).reshape(-1, 3)[order]
    truth = truth[:, order]
    return BatchResult(
        truth[0],
        truth[1],
        np.degrees(truth[2]),
        odo[:, 0],
        odo[:, 1],
        odo[:, 2],
        ticks[order],
        steps[order],
    )
