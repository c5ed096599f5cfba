"""`lejon fit --recording`: the simulator's physical `[sim]` parameters fitted to a robot's recorded
runs — the wheel ticks over time under the recorded motor commands, not only end poses.

A recording holds, for every time base k, the RCX's motor command answering sample k
(`rcx/motors`, seq k) and the raw counts of sample k+1 (`rcx/sensors`). The simulated RCX
(`RcxSimCore`, noise off: the robot's own spread is not a physical parameter) is driven open loop
by the same commands from power-on, and its counts are set against the recorded ones: the loss is
the mean square of the difference of the counts, both wheels, over every time base of every
recording; how well a profile predicts is said per recording in ticks per time base (RMS) and in
the final counts, and per figure in end poses (`figure_poses`): the recorded and the predicted
ticks of the figure's time bases through the navigator's odometry (lejon_bus.odometry, arc), both
from the odometric pose the recorded ticks give at the figure's start. The
counts are integers, so the loss is a staircase in the parameters; the optimiser is scipy's
differential evolution within physical bounds (no gradient), its population seeded with the
profile's own values. Pure: recordings in, parameters and figures out. A recording must begin
with the robot at rest at power-on (seq 0), as a `lejon record` started before the daemon's first
figure does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import msgspec
import numpy as np
import numpy.typing as npt

from lejon_bus.errors import InvalidInput
from lejon_bus.kinematics import Constants
from lejon_bus.odometry import PoseArrays, odometry_step
from schemas.common import Pose
from schemas.drive import TERMINAL_EVENTS, MotionEvent
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, SensorSample, TruthPose
from schemas.steer import SteerCommand, SteerSetup
from services.calibration.fit import BOUNDS
from services.rcx_sim.core import RcxSimCore
from services.recording.read import Recording

DEFAULT_PARAMS = ("battery", "motor_lag_ms")
"""What a recording of a robot's figures shows best: its speed at each power level (the battery's
torque factor) and how fast a wheel gets there (the motor's lag); the bounds are `lejon fit`'s
(services.calibration.fit.BOUNDS)."""


@dataclass(frozen=True)
class Span:
    """One figure's time bases: from the sample at which it was set up (`steer/command` setup or
    `drive/event/started`, whichever came first) to the sample its terminal event names (the
    latest sample then, for an event without one)."""

    command_id: str
    figure_index: int
    kind: str
    """The terminal event: finished, cancelled, failed."""
    first: int
    last: int


@dataclass(frozen=True)
class Trace:
    """One robot's recorded time bases: the command of each, the counts it led to (NaN: missing)."""

    robot: str
    commands: list[MotorCommand]
    counts: npt.NDArray[np.float64]
    """(N, 2): raw left/right counts of sample k+1 after command k."""
    figures: list[Span] = field(default_factory=list)
    truth: dict[int, Pose] = field(default_factory=dict)
    """`rcx/truth` by sample seq (the simulator's, from its origin at power-on); empty: none recorded."""


def traces(recording: Recording) -> list[Trace]:
    """One trace per robot of the recording, from its first command at seq 0 to its last."""
    commands: dict[str, dict[int, MotorCommand]] = {}
    samples: dict[str, dict[int, SensorSample]] = {}
    truth: dict[str, dict[int, Pose]] = {}
    now: dict[str, int] = {}
    starts: dict[tuple[str, str, int], int] = {}
    figures: dict[str, list[Span]] = {}
    for m in recording.bus():
        robot, suffix = m.key.split("/", 2)[1:]
        if suffix == "rcx/motors":
            command = msgspec.json.decode(m.payload, type=MotorCommand)
            commands.setdefault(robot, {})[command.seq] = command
        elif suffix == "rcx/sensors":
            sample = msgspec.json.decode(m.payload, type=SensorSample)
            samples.setdefault(robot, {})[sample.seq] = sample
            now[robot] = sample.seq
        elif suffix == "rcx/truth":
            true = msgspec.json.decode(m.payload, type=TruthPose)
            truth.setdefault(robot, {})[true.seq] = true.pose
        elif suffix == "steer/command":
            steer = msgspec.json.decode(m.payload, type=SteerCommand)
            if isinstance(steer, SteerSetup):
                starts.setdefault((robot, steer.command_id, steer.figure_index), now.get(robot, 0))
        elif suffix.startswith("drive/event/"):
            event = msgspec.json.decode(m.payload, type=MotionEvent)
            figure = (robot, event.command_id, event.figure_index)
            if event.kind == "started":
                starts.setdefault(figure, now.get(robot, 0))
            elif event.kind in TERMINAL_EVENTS and figure in starts:  # else: cancelled in the queue
                last = now.get(robot, 0) if event.seq is None else event.seq
                span = Span(event.command_id, event.figure_index, event.kind, starts[figure], last)
                figures.setdefault(robot, []).append(span)
    out = []
    for robot, by_seq in commands.items():
        if 0 not in by_seq:
            raise InvalidInput("recording", f"{robot}: the recording does not begin at power-on (seq 0)")
        last = max(by_seq)
        missing = [k for k in range(last + 1) if k not in by_seq]
        if missing:
            raise InvalidInput(
                "recording", f"{robot}: the motor command of time base {missing[0]} is missing"
            )
        got = samples.get(robot, {})
        counts = np.full((last + 1, 2), np.nan)
        for k in range(last + 1):
            s = got.get(k + 1)
            if s is not None:
                counts[k] = (s.ticks_left, s.ticks_right)
        spans = [f for f in figures.get(robot, []) if f.first <= f.last <= last + 1]
        out.append(Trace(robot, [by_seq[k] for k in range(last + 1)], counts, spans, truth.get(robot, {})))
    return out


def with_sim(profile: DriveParameters, values: Mapping[str, float]) -> DriveParameters:
    return msgspec.structs.replace(profile, sim=msgspec.structs.replace(profile.sim, **values))


def predict(profile: DriveParameters, trace: Trace) -> npt.NDArray[np.float64]:
    """(N, 2): the simulated robot's raw counts after each recorded command, from power-on."""
    sim = RcxSimCore(profile, 0, noise=False)
    out = np.empty((len(trace.commands), 2))
    for k, command in enumerate(trace.commands):
        sample = sim.step(msgspec.structs.replace(command, seq=sim.seq))
        out[k] = (sample.ticks_left, sample.ticks_right)
    return out


def per_time_base(counts: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    return np.diff(np.vstack([np.zeros((1, 2)), counts]), axis=0)


@dataclass(frozen=True)
class Prediction:
    """How well a profile predicts a trace: ticks per time base and the final counts."""

    robot: str
    time_bases: int
    rms_ticks: float
    """Root mean square of (predicted − recorded) ticks per time base, both wheels."""
    end_ticks: tuple[float, float]
    """Predicted − recorded final counts, left and right."""


def prediction(profile: DriveParameters, trace: Trace) -> Prediction:
    got = predict(profile, trace)
    ok = ~np.isnan(trace.counts).any(axis=1) & ~np.isnan(np.vstack([[0, 0], trace.counts[:-1]])).any(axis=1)
    error = (per_time_base(got) - per_time_base(np.nan_to_num(trace.counts)))[ok]
    last = int(np.flatnonzero(~np.isnan(trace.counts).any(axis=1))[-1])
    end = got[last] - trace.counts[last]
    return Prediction(trace.robot, len(trace.commands), float(np.sqrt(np.mean(error**2))), (end[0], end[1]))


@dataclass(frozen=True)
class FigurePose:
    """One figure's end as recorded and as a profile predicts it (cm, degrees)."""

    span: Span
    recorded: Pose
    """The odometric end pose of the recorded ticks, from power-on (the simulator's frame)."""
    predicted: Pose
    """The predicted ticks of the figure's time bases from the recorded pose at its start."""
    truth: Pose | None
    """`rcx/truth` at the end sample; None: not recorded."""
    ticks: tuple[float, float]
    """Predicted − recorded ticks over the figure, left and right."""

    @property
    def position_cm(self) -> float:
        """How far the predicted end is from the recorded odometric one."""
        p, r = self.predicted, self.recorded
        return float(np.hypot(p.x_cm - r.x_cm, p.y_cm - r.y_cm))

    @property
    def heading_deg(self) -> float:
        return self.predicted.theta_deg - self.recorded.theta_deg

    @property
    def truth_cm(self) -> float | None:
        """How far the predicted end is from the true one."""
        p, t = self.predicted, self.truth
        return None if t is None else float(np.hypot(p.x_cm - t.x_cm, p.y_cm - t.y_cm))

    @property
    def truth_deg(self) -> float | None:
        return None if self.truth is None else self.predicted.theta_deg - self.truth.theta_deg


def _cumulative(counts: npt.NDArray[np.float64]) -> npt.NDArray[np.float64]:
    """(N + 1, 2): the counts of samples 0..N (0 at power-on), a missing sample holding the last."""
    out = np.vstack([np.zeros((1, 2)), counts])
    for k in range(1, len(out)):
        if np.isnan(out[k]).any():
            out[k] = out[k - 1]
    return out


def _poses(start: Pose, raw: npt.NDArray[np.float64], constants: Constants, sign: int) -> list[Pose]:
    """The odometric pose after each step of the raw counts `raw` (M, 2), from `start` at raw[0]."""
    pose = PoseArrays(np.array(start.x_cm), np.array(start.y_cm), np.array(np.radians(start.theta_deg)))
    out = [start]
    for d in sign * np.diff(raw, axis=0):
        pose = odometry_step(pose, d[0], d[1], constants)
        out.append(Pose(float(pose.x), float(pose.y), float(np.degrees(pose.theta))))
    return out


def figure_poses(profile: DriveParameters, trace: Trace) -> list[FigurePose]:
    """Every figure of the trace: its recorded odometric end pose against the one the profile's
    simulator predicts, both through the navigator's odometry (the profile's constants, arc)."""
    constants = Constants.of(profile)
    sign = -1 if profile.sensors_count_backward else 1
    recorded = _cumulative(trace.counts)
    predicted = np.vstack([np.zeros((1, 2)), predict(profile, trace)])
    along = _poses(Pose(), recorded, constants, sign)
    out = []
    for span in trace.figures:
        a, b = span.first, span.last
        start = along[a]
        end = _poses(start, predicted[a : b + 1], constants, sign)[-1]
        truth = trace.truth.get(b)
        ticks = (predicted[b] - predicted[a]) - (recorded[b] - recorded[a])
        out.append(FigurePose(span, along[b], end, truth, (float(ticks[0]), float(ticks[1]))))
    return out


def loss(profile: DriveParameters, recorded: Sequence[Trace]) -> float:
    """Mean square of (predicted − recorded) counts over every recorded time base of every trace:
    the counts, not their steps, so that a speed a tick too slow adds up over a figure."""
    errors = []
    for t in recorded:
        ok = ~np.isnan(t.counts).any(axis=1)
        errors.append((predict(profile, t) - t.counts)[ok].ravel())
    return float(np.mean(np.concatenate(errors) ** 2))


@dataclass(frozen=True)
class TraceFit:
    start: dict[str, float]
    best: dict[str, float]
    start_loss: float
    best_loss: float
    evaluations: int


def fit(
    profile: DriveParameters,
    recorded: Sequence[Trace],
    search: Mapping[str, tuple[float, float]] | None = None,
    seed: int = 0,
    max_generations: int = 40,
) -> TraceFit:
    """The `[sim]` parameters of `search` (name → bounds; default DEFAULT_PARAMS) that predict the
    recorded ticks best (differential evolution)."""
    from scipy.optimize import Bounds, differential_evolution

    search = search or {p: BOUNDS[p] for p in DEFAULT_PARAMS}
    if not recorded:
        raise InvalidInput("recording", "holds no robot's motor commands")
    params = list(search)
    bounds = [search[p] for p in params]
    start = {p: float(getattr(profile.sim, p)) for p in params}
    x0 = [min(max(start[p], lo), hi) for p, (lo, hi) in zip(params, bounds, strict=True)]
    count = 0

    def objective(x: npt.NDArray[np.float64]) -> float:
        nonlocal count
        count += 1
        return loss(with_sim(profile, dict(zip(params, (float(v) for v in x), strict=True))), recorded)

    result = differential_evolution(
        objective,
        Bounds([lo for lo, _ in bounds], [hi for _, hi in bounds]),
        x0=x0,
        seed=seed,
        maxiter=max_generations,
        popsize=8,
        tol=1e-6,
        polish=False,
    )
    best = {p: float(v) for p, v in zip(params, result.x, strict=True)}
    return TraceFit(start, best, loss(profile, recorded), float(result.fun), count)
