"""`lejon fit`: the simulator's physical `[sim]` parameters fitted to a measurement table.

Every cell of the table is driven `runs` times on the batch simulation (robots of seeds
0..runs−1, the same robots at every evaluation, so the objective is deterministic), and the
simulated means of M and B are set against the measured ones. The objective is the mean of a
soft-L1 loss of each residual over its tolerance (3 cm, 10°: the calibration targets), so one
wild cell (table 4.4 at power 0) cannot dominate it. The optimiser is scipy's differential
evolution within physical bounds, started with the profile's own values in its population, so
the result is never worse than the start. Pure: the clock comes in as `out_of_time`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import msgspec
import numpy as np
import numpy.typing as npt

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import plan, velocity
from lejon_bus.kinematics import Constants
from schemas.figures import Figure, Translate
from schemas.profile import ControllerName, DriveParameters, SimParameters
from services.calibration import NAVIGATOR_WHEEL_DIAMETER_CM, navigator_setup
from services.harness import SimulationStuck, simulate_batch
from services.measurements import POSE, Measurement

if TYPE_CHECKING:
    from scipy.optimize import OptimizeResult

BOUNDS: dict[str, tuple[float, float]] = {
    "command_latency_ms": (0.0, 100.0),
    "battery": (0.7, 1.2),
    "motor_lag_ms": (20.0, 600.0),
    "brake_decel": (10.0, 2000.0),
    "brake_time_constant_ms": (0.0, 500.0),
    "float_decel": (10.0, 1000.0),
    "turn_speed_factor": (0.3, 1.0),
    "rolling_diameter_scale": (0.9, 1.1),
    "axle_scale": (0.9, 1.2),
    "motor_gain_mismatch": (-0.05, 0.05),
    "backlash_ticks": (0.0, 3.0),
    "sensor_max_rate": (50.0, 1000.0),
}
"""The physical `[sim]` parameters the fit may move, with the default bounds (physically
plausible for LEGO robots; `--parameters NAME=LO:HI` sets others). The spreads (`*_sd`) shape
the scatter more than the means, so they are not fitted by default."""

TOLERANCE = {"x_cm": 3.0, "y_cm": 3.0, "theta_deg": 10.0}
"""The scale of a residual in the loss: the calibration targets (±3 cm, ±10°)."""

POPSIZE = 3
"""Differential evolution's population per parameter: small, because one evaluation drives
the whole table; the profile's own values are one member."""

LOCAL_SPREAD = 0.1
"""A local search starts its population within ±this share of each parameter's range around
the profile's values: a refit of a calibrated profile spends its budget near it."""

Search = Literal["local", "global"]


@dataclass(frozen=True)
class Simulated:
    """Simulated means of one cell: M (ground truth) and B (what the drive computed), x/y/θ."""

    m: tuple[float, float, float]
    b: tuple[float, float, float]


@dataclass(frozen=True)
class Residual:
    row: int
    quantity: str
    """`M x_cm`, `B theta_deg`, ..."""
    measured: float
    simulated: float

    @property
    def residual(self) -> float:
        return self.simulated - self.measured

    @property
    def within(self) -> bool:
        return abs(self.residual) <= TOLERANCE[self.quantity.split()[1]]


def _software(profile: DriveParameters, row: Measurement) -> tuple[DriveParameters, ControllerName]:
    if row.controller == "rotation-navigator":
        nav = navigator_setup(profile, NAVIGATOR_WHEEL_DIAMETER_CM)
        return msgspec.structs.replace(nav, stop=row.stop), "open-loop"
    return msgspec.structs.replace(profile, stop=row.stop), row.controller


def check_rows(profile: DriveParameters, rows: Sequence[Measurement]) -> None:
    """Every cell is a figure this robot can drive: its power a level of the profile that moves
    the wheels (the batch simulation would otherwise wait for a robot that never arrives)."""
    for i, row in enumerate(rows):
        field = f"measurements[{i}] ({row.label()})"
        plan(row.figure, profile, field)
        if velocity(profile, row.power) <= 0:
            raise InvalidInput(
                f"{field}.power",
                f"the profile's velocity_vector gives 0 ticks per time base at level {row.power}",
            )


def simulate_table(profile: DriveParameters, rows: Sequence[Measurement], runs: int) -> list[Simulated]:
    """Each row driven `runs` times (seeds 0..runs−1); one batch per software and stop rule."""
    groups: dict[tuple[str, str], list[int]] = {}
    for i, row in enumerate(rows):
        groups.setdefault((row.controller, row.stop), []).append(i)
    out: dict[int, Simulated] = {}
    for members in groups.values():
        setup, controller = _software(profile, rows[members[0]])
        figures: list[Figure] = [rows[i].figure for i in members for _ in range(runs)]
        software = rows[members[0]].controller
        correct = False if software in ("lejon2006", "rotation-navigator") else None  # 2006: no MoveMentor
        seeds = list(range(runs)) * len(members)
        result = simulate_batch(setup, figures, seeds, controller=controller, correct=correct)
        tpc = Constants.of(setup).tpc
        for k, i in enumerate(members):
            part = slice(k * runs, (k + 1) * runs)
            m = (result.truth_x[part], result.truth_y[part], result.truth_theta_deg[part])
            means = tuple(float(np.mean(a)) for a in m)
            if rows[i].controller != "rotation-navigator":
                b = (result.odo_x[part], result.odo_y[part], result.odo_theta_deg[part])
                b_means = tuple(float(np.mean(a)) for a in b)
            elif isinstance(rows[i].figure, Translate):  # it sees neither y nor θ (table 4.2)
                b_means = (float(np.mean(result.ticks[part].mean(axis=1))) / tpc, 0.0, 0.0)
            else:  # it reports the commanded angle (table 4.4)
                b_means = (0.0, 0.0, rows[i].size)
            out[i] = Simulated(means, b_means)  # type: ignore[arg-type]
    return [out[i] for i in range(len(rows))]


def residuals(rows: Sequence[Measurement], simulated: Sequence[Simulated]) -> list[Residual]:
    """Every measured value of every row against its simulated mean."""
    out = []
    for i, (row, sim) in enumerate(zip(rows, simulated, strict=True)):
        for which, measured, values in (("M", row.m, sim.m), ("B", row.b, sim.b)):
            for q, value, s in zip(POSE, measured, values, strict=True):
                if value is not None:
                    out.append(Residual(i, f"{which} {q}", value, s))
    return out


def loss(res: Sequence[Residual]) -> float:
    """Mean soft-L1 of the residuals over their tolerance: quadratic within, linear beyond."""
    z = np.array([r.residual / TOLERANCE[r.quantity.split()[1]] for r in res])
    return float(np.mean(2.0 * (np.sqrt(1.0 + z * z) - 1.0)))


def with_parameters(profile: DriveParameters, values: dict[str, float]) -> DriveParameters:
    return msgspec.structs.replace(profile, sim=msgspec.structs.replace(profile.sim, **values))


def parse_parameters(specs: Sequence[str]) -> dict[str, tuple[float, float]]:
    """`NAME` (default bounds) or `NAME=LO:HI`; a bad one fails naming `parameters`."""
    fields = {f.name for f in msgspec.structs.fields(SimParameters)}
    out = {}
    for spec in specs:
        name, _, rng = spec.partition("=")
        if name not in fields or name == "internal_step_ms":
            raise InvalidInput("parameters", f"{name!r} is not a physical [sim] parameter")
        if not rng:
            if name not in BOUNDS:
                raise InvalidInput("parameters", f"{name} has no default bounds: give {name}=LO:HI")
            out[name] = BOUNDS[name]
            continue
        lo_text, _, hi_text = rng.partition(":")
        try:
            lo, hi = float(lo_text), float(hi_text)
        except ValueError:
            raise InvalidInput("parameters", f"{spec!r}: the bounds must be LO:HI numbers") from None
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidInput("parameters", f"{spec!r}: the bounds must be finite with LO < HI")
        out[name] = (lo, hi)
    if not out:
        raise InvalidInput("parameters", "name at least one parameter")
    return out


@dataclass(frozen=True)
class Progress:
    evaluations: int
    generation: int
    best_loss: float


@dataclass(frozen=True)
class FitResult:
    start: dict[str, float]
    best: dict[str, float]
    start_loss: float
    best_loss: float
    evaluations: int
    generations: int
    converged: bool
    """The optimiser met its tolerance (else it ran out of time or generations)."""


def fit(
    profile: DriveParameters,
    rows: Sequence[Measurement],
    bounds: dict[str, tuple[float, float]],
    *,
    runs: int,
    seed: int,
    out_of_time: Callable[[], bool] = lambda: False,
    progress: Callable[[Progress], None] | None = None,
    max_generations: int = 1000,
    search: Search = "local",
) -> FitResult:
    """The parameters in `bounds` that minimise `loss` on `rows`; the others stay the profile's.

    `global` spreads the first population over the whole bounds (latin hypercube), `local`
    within LOCAL_SPREAD of the profile's values; either way the profile's values are a member."""
    from scipy.optimize import (
        Bounds,
        differential_evolution,
    )  # here: every `lejon` command would pay its import

    check_rows(profile, rows)
    names = list(bounds)
    start = {n: float(min(max(getattr(profile.sim, n), bounds[n][0]), bounds[n][1])) for n in names}
    x0 = np.array([start[n] for n in names])
    lo, hi = np.array([bounds[n][0] for n in names]), np.array([bounds[n][1] for n in names])
    init: Literal["latinhypercube"] | npt.NDArray[np.float64] = "latinhypercube"
    if search == "local":
        size = max(5, POPSIZE * len(names))
        unit = np.random.default_rng(seed).uniform(-1.0, 1.0, (size, len(names)))
        near = np.clip(x0 + unit * LOCAL_SPREAD * (hi - lo), lo, hi)
        near[0] = x0
        init = near
    best: list[tuple[float, dict[str, float]]] = []
    seen: dict[tuple[float, ...], float] = {}
    count = generation = 0

    def objective(x: npt.NDArray[np.float64]) -> float:
        nonlocal count
        key = tuple(float(v) for v in x)
        if key in seen:
            return seen[key]
        if out_of_time() and best:
            return math.inf  # the generation runs out at once; the best so far stands
        values = dict(zip(names, key, strict=True))
        try:
            value = loss(residuals(rows, simulate_table(with_parameters(profile, values), rows, runs)))
        except SimulationStuck:
            value = math.inf
        count += 1
        seen[key] = value
        if not best or value < best[0][0]:
            best[:] = [(value, values)]
        if progress is not None:
            progress(Progress(count, generation, best[0][0]))
        return value

    start_loss = objective(x0)

    def callback(intermediate_result: OptimizeResult) -> None:  # the name tells scipy the signature
        nonlocal generation
        generation += 1
        if out_of_time():
            raise StopIteration  # scipy's way to end the search from a callback

    result = differential_evolution(
        objective,
        Bounds(lo, hi),
        x0=x0,
        popsize=POPSIZE,
        init=init,
        maxiter=max_generations,
        seed=seed,
        polish=False,
        tol=0.0,  # converged only when the population's losses are all alike, else the budget ends it
        atol=1e-9,
        callback=callback,
    )
    return FitResult(
        start,
        best[0][1],
        start_loss,
        best[0][0],
        count,
        generation,
        bool(result.success) and not out_of_time(),
    )
