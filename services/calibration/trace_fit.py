"""`lejon fit --recording`: the simulator's physical `[sim]` parameters fitted to a robot's recorded
runs — the wheel ticks over time under the recorded motor commands, not only end poses.

A recording holds, for every time base k, the RCX's motor command answering sample k
(`rcx/motors`, seq k) and the raw counts of sample k+1 (`rcx/sensors`). The simulated RCX
(`RcxSimCore`, noise off: the robot's own spread is not a physical parameter) is driven open loop
by the same commands from power-on, and its counts are set against the recorded ones: the loss is
the mean square of the difference of the counts, both wheels, over every time base of every
recording; how well a profile predicts is said per recording in ticks per time base (RMS) and in
the final counts. The
counts are integers, so the loss is a staircase in the parameters; the optimiser is scipy's
differential evolution within physical bounds (no gradient), its population seeded with the
profile's own values. Pure: recordings in, parameters and figures out. A recording must begin
with the robot at rest at power-on (seq 0), as a `lejon record` started before the daemon's first
figure does.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import msgspec
import numpy as np
import numpy.typing as npt

from lejon_bus.errors import InvalidInput
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, SensorSample
from services.calibration.fit import BOUNDS
from services.rcx_sim.core import RcxSimCore
from services.recording.read import Recording

DEFAULT_PARAMS = ("battery", "motor_lag_ms")
"""What a recording of a robot's figures shows best: its speed at each power level (the battery's
torque factor) and how fast a wheel gets there (the motor's lag); the bounds are `lejon fit`'s
(services.calibration.fit.BOUNDS)."""


@dataclass(frozen=True)
class Trace:
    """One robot's recorded time bases: the command of each, the counts it led to (NaN: missing)."""

    robot: str
    commands: list[MotorCommand]
    counts: npt.NDArray[np.float64]
    """(N, 2): raw left/right counts of sample k+1 after command k."""


def traces(recording: Recording) -> list[Trace]:
    """One trace per robot of the recording, from its first command at seq 0 to its last."""
    commands: dict[str, dict[int, MotorCommand]] = {}
    samples: dict[str, dict[int, SensorSample]] = {}
    for m in recording.bus():
        robot, suffix = m.key.split("/", 2)[1:]
        if suffix == "rcx/motors":
            command = msgspec.json.decode(m.payload, type=MotorCommand)
            commands.setdefault(robot, {})[command.seq] = command
        elif suffix == "rcx/sensors":
            sample = msgspec.json.decode(m.payload, type=SensorSample)
            samples.setdefault(robot, {})[sample.seq] = sample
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
        out.append(Trace(robot, [by_seq[k] for k in range(last + 1)], counts))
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
