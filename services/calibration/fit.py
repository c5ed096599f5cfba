"""`lejon fit`: the simulator's physical `[sim]` parameters fitted to a measurement table.

Every cell of the table is driven on the batch simulation, each on as many robots as its
scatter asks (`runs_for_noise`; seeds 0..n−1, the same robots at every evaluation: common
random numbers, so the objective is deterministic), and the simulated means of M and B are set
against the measured ones. The loss is what the calibration is judged by: the cells expected
outside their tolerance (±3 cm, ±10°; a CURVE ±6 cm, ±12°), each a smoothed hinge capped at one
cell, so a cell no model meets (table 4.1 at P0) cannot dominate (`score`). The optimiser is
scipy's differential evolution within physical bounds, started with the profile's own values in
its population, so the result is never worse than the start. Pure: the clock comes in as `out_of_time`."""

from __future__ import annotations

import math
from collections.abc import Callable, Collection, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal

import msgspec
import numpy as np
import numpy.typing as npt

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import plan, velocity
from lejon_bus.kinematics import Constants
from schemas.figures import Curve, Figure, Translate
from schemas.profile import ControllerName, DriveParameters, SimParameters
from services.calibration.calibrate import (
    CURVE_TOLERANCE_CM,
    CURVE_TOLERANCE_DEG,
    NAVIGATOR_WHEEL_DIAMETER_CM,
    navigator_setup,
)
from services.calibration.measurement_csv import POSE, Measurement
from services.harness.batch import simulate_batch
from services.harness.lockstep import SimulationStuck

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
"""A cell's value is met within ±this: the calibration targets (±3 cm, ±10°)."""

CURVE_TOLERANCE = {"x_cm": CURVE_TOLERANCE_CM, "y_cm": CURVE_TOLERANCE_CM, "theta_deg": CURVE_TOLERANCE_DEG}
"""A CURVE's values are met within ±this (±6 cm, ±12°): the target of table 4.5,
as `lejon calibrate` counts it; a curve's end pose scatters more than a line's."""


def tolerance_of(figure: Figure, quantity: str) -> float:
    """The tolerance of one value (`M x_cm`, ...) of a cell driving `figure`."""
    table = CURVE_TOLERANCE if isinstance(figure, Curve) else TOLERANCE
    return table[quantity.split()[1]]


SMOOTH_WIDTH = 0.25
"""The count's edge is blurred over about ±this share of the tolerance (`p_within`)."""

SMOOTH_WEIGHT = 0.1
"""Weight of the bounded smooth term z²/(1+z²) beside the count: small, so a cell brought
within its tolerance outweighs any shrinking of the misses."""

NOISE_SHARE = 1.0 / 3.0
"""The seeds' standard error of a simulated mean may be at most this share of its tolerance
(`runs_for_noise`): the noise of the fit's robots stays well below what it is judged on."""

MAX_RUNS = 60
"""At most this many runs per cell: a 400 cm TRANSLATE at P7 would need ~180 for NOISE_SHARE."""

POPSIZE = 1
"""Differential evolution's population per parameter (12 for the 12 default parameters): one
evaluation drives the whole table (1.5 s for tables 4.1-4.4 at load 1, 3-5 s for 4.1 + 4.3 on
the shared machine), so 280 s are 60-190 evaluations; a population of 12 gets 4-7 generations
out of 60-90 of them, one of 3 per parameter 2-5 out of 100-170. The profile's own values are
one member."""

LOCAL_SPREAD = 0.03
"""A local search starts its population within ±this share of each parameter's range around
the profile's values: a refit of a calibrated profile spends its budget near it (±0.6 % of the
rolling diameter, 2.4 cm over 400 cm: about the tolerance)."""

RECOMBINATION = 0.3
"""Differential evolution's crossover: a trial takes ~30 % of its parameters from the mutant,
the rest from its parent, a step near the start rather than a jump in all twelve."""

Search = Literal["local", "global"]


@dataclass(frozen=True)
class Simulated:
    """Simulated means of one cell over its runs: M (ground truth) and B (what the drive
    computed), x/y/θ, and the standard error of each mean (sd over the runs / √runs)."""

    m: tuple[float, float, float]
    b: tuple[float, float, float]
    m_se: tuple[float, float, float] = (0.0, 0.0, 0.0)
    b_se: tuple[float, float, float] = (0.0, 0.0, 0.0)
    runs: int = 1


@dataclass(frozen=True)
class Residual:
    row: int
    quantity: str
    """`M x_cm`, `B theta_deg`, ..."""
    measured: float
    simulated: float
    se: float = 0.0
    """Standard error of the simulated mean: the seeds' noise."""
    limit: float | None = None
    """The value's tolerance (`tolerance_of` its row's figure); None: TOLERANCE's."""

    @property
    def residual(self) -> float:
        return self.simulated - self.measured

    @property
    def tolerance(self) -> float:
        return TOLERANCE[self.quantity.split()[1]] if self.limit is None else self.limit

    @property
    def within(self) -> bool:
        return abs(self.residual) <= self.tolerance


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


def _stats(values: Sequence[npt.NDArray[np.float64]]) -> tuple[tuple[float, ...], tuple[float, ...]]:
    n = len(values[0])
    means = tuple(float(np.mean(a)) for a in values)
    se = tuple(float(np.std(a, ddof=1)) / math.sqrt(n) if n > 1 else 0.0 for a in values)
    return means, se


def simulate_table(
    profile: DriveParameters, rows: Sequence[Measurement], runs: int | Sequence[int]
) -> list[Simulated]:
    """Row i driven runs[i] times (robots of seeds 0..runs[i]−1: common random numbers, the
    same robots for every candidate); one batch per software and stop rule."""
    counts = [runs] * len(rows) if isinstance(runs, int) else list(runs)
    groups: dict[tuple[str, str], list[int]] = {}
    for i, row in enumerate(rows):
        groups.setdefault((row.controller, row.stop), []).append(i)
    out: dict[int, Simulated] = {}
    for members in groups.values():
        setup, controller = _software(profile, rows[members[0]])
        figures: list[Figure] = [rows[i].figure for i in members for _ in range(counts[i])]
        software = rows[members[0]].controller
        correct = False if software in ("lejon2006", "rotation-navigator") else None  # 2006: no MoveMentor
        seeds = [s for i in members for s in range(counts[i])]
        result = simulate_batch(setup, figures, seeds, controller=controller, correct=correct)
        tpc = Constants.of(setup).tpc
        first = 0
        for i in members:
            part = slice(first, first + counts[i])
            first += counts[i]
            m, m_se = _stats((result.truth_x[part], result.truth_y[part], result.truth_theta_deg[part]))
            if rows[i].controller != "rotation-navigator":
                b, b_se = _stats((result.odo_x[part], result.odo_y[part], result.odo_theta_deg[part]))
            elif isinstance(rows[i].figure, Translate):  # it sees neither y nor θ (table 4.2)
                (bx,), (bx_se,) = _stats((result.ticks[part].mean(axis=1) / tpc,))
                b, b_se = (bx, 0.0, 0.0), (bx_se, 0.0, 0.0)
            else:  # it reports the commanded angle (table 4.4)
                b, b_se = (0.0, 0.0, rows[i].size), (0.0, 0.0, 0.0)
            out[i] = Simulated(m, b, m_se, b_se, counts[i])  # type: ignore[arg-type]
    return [out[i] for i in range(len(rows))]


def residuals(rows: Sequence[Measurement], simulated: Sequence[Simulated]) -> list[Residual]:
    """Every measured value of every row against its simulated mean."""
    out = []
    for i, (row, sim) in enumerate(zip(rows, simulated, strict=True)):
        for which, measured, values, errors in (("M", row.m, sim.m, sim.m_se), ("B", row.b, sim.b, sim.b_se)):
            for q, value, s, se in zip(POSE, measured, values, errors, strict=True):
                if value is not None:
                    quantity = f"{which} {q}"
                    out.append(Residual(i, quantity, value, s, se, tolerance_of(row.figure, quantity)))
    return out


def runs_for_noise(
    simulated: Sequence[Simulated], rows: Sequence[Measurement], runs: int, max_runs: int
) -> list[int]:
    """Runs per row so that the seeds' standard error of each of its means is at most
    NOISE_SHARE of the tolerance (sd from a pilot `simulated`), within runs..max_runs: a
    TRANSLATE of 400 cm scatters ±5-13 cm from robot to robot and needs ~60 robots for ±1 cm,
    a ROTATE of 45° a few."""
    out = []
    for res in _by_row(residuals(rows, simulated), len(rows)):
        worst = max((r.se * math.sqrt(simulated[r.row].runs) / r.tolerance for r in res), default=0.0)
        out.append(min(max_runs, max(runs, math.ceil((worst / NOISE_SHARE) ** 2))))
    return out


def _by_row(res: Sequence[Residual], n: int) -> list[list[Residual]]:
    out: list[list[Residual]] = [[] for _ in range(n)]
    for r in res:
        out[r.row].append(r)
    return out


def p_within(residual: float, tolerance: float, se: float) -> float:
    """Probability that the mean lies within ±tolerance of the measurement: the residual blurred
    by a normal of σ = √(se² + (SMOOTH_WIDTH·tolerance)²), the seeds' noise plus a smoothing that
    gives the count a slope near its edge (0.5 at the edge, 0.98 at half the tolerance)."""
    sigma = math.hypot(se, SMOOTH_WIDTH * tolerance)
    return _phi((tolerance - residual) / sigma) - _phi((-tolerance - residual) / sigma)


def _phi(z: float) -> float:
    return 0.5 * (1.0 + math.erf(z / math.sqrt(2.0)))


def figure_groups(rows: Sequence[Measurement]) -> list[list[int]]:
    """Rows that differ only in the power level (same figure and size, software, stop rule),
    two or more: the calibration judges table 4.3 by the mean over the power levels."""
    keys: dict[tuple[object, ...], list[int]] = {}
    for i, row in enumerate(rows):
        f = row.figure
        keys.setdefault((type(f).__name__, row.label().split(" P")[0], row.controller, row.stop), []).append(
            i
        )
    return [members for members in keys.values() if len(members) > 1]


def group_residuals(rows: Sequence[Measurement], res: Sequence[Residual]) -> list[Residual]:
    """Per group of `figure_groups` and quantity, the mean residual over the power levels (a
    Residual of the means; its row is the group's first): table 4.3's M overshoot is judged so."""
    by_row = _by_row(res, len(rows))
    out = []
    for members in figure_groups(rows):
        quantities: dict[str, list[Residual]] = {}
        for i in members:
            for r in by_row[i]:
                quantities.setdefault(r.quantity, []).append(r)
        for q, rs in quantities.items():
            if len(rs) < 2:
                continue
            se = math.sqrt(sum(r.se**2 for r in rs)) / len(rs)
            mean = Residual(
                members[0],
                q,
                float(np.mean([r.measured for r in rs])),
                float(np.mean([r.simulated for r in rs])),
                se,
                rs[0].limit,
            )
            out.append(mean)
    return out


@dataclass(frozen=True)
class Score:
    loss: float
    cells_within: int
    """Cells whose every measured value is within its tolerance (what `lejon calibrate` counts)."""
    cells: int
    groups_within: int
    """Means over the power levels (per figure and quantity, `group_residuals`) within."""
    groups: int
    expected_misses: float
    """Cells and groups expected outside their tolerance, Σ 1 − Π p_within."""


def score(rows: Sequence[Measurement], res: Sequence[Residual], means_only: Collection[int] = ()) -> Score:
    """The loss the fit minimises, in [0, 1 + SMOOTH_WEIGHT]: the share of the cells expected
    outside their tolerance — a cell counts once however far out, so a cell no parameter can meet
    (table 4.1 at P0, 4.4's 148° at P0) cannot dominate — plus SMOOTH_WEIGHT times the mean of
    z²/(1+z²), z = residual / tolerance, over their values: a small, bounded term that still has
    a slope inside the tolerance and far outside it. The rows in `means_only` count by the means
    of their measured (M) values over the power levels instead (`group_residuals`, one term per
    figure and quantity): a table whose cells scatter from power to power more than any model,
    judged as `lejon calibrate` judges table 4.3 (its B, the 2006 odometry, is ~6° off the
    model's in every angle whatever the parameters: it would pull M to its edge)."""
    cells = [c for i, c in enumerate(_by_row(res, len(rows))) if c and i not in means_only]
    groups = [g for g in group_residuals(rows, res) if g.row in means_only and g.quantity[0] == "M"]
    terms = cells + [[g] for g in groups]
    if not terms:
        raise InvalidInput("measurements", "no measured value to fit")
    misses = sum(1.0 - math.prod(p_within(r.residual, r.tolerance, r.se) for r in t) for t in terms)
    z2 = np.array([(r.residual / r.tolerance) ** 2 for t in terms for r in t])
    return Score(
        misses / len(terms) + SMOOTH_WEIGHT * float(np.mean(z2 / (1.0 + z2))),
        sum(all(r.within for r in c) for c in cells),
        len(cells),
        sum(g.within for g in groups),
        len(groups),
        misses,
    )


def loss(rows: Sequence[Measurement], res: Sequence[Residual], means_only: Collection[int] = ()) -> float:
    return score(rows, res, means_only).loss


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
    runs: list[int]
    """The runs of every row (`runs_for_noise`), the same at every evaluation."""


def fit(
    profile: DriveParameters,
    rows: Sequence[Measurement],
    bounds: dict[str, tuple[float, float]],
    *,
    runs: int,
    seed: int,
    max_runs: int | None = None,
    means_only: Collection[int] = (),
    out_of_time: Callable[[], bool] = lambda: False,
    progress: Callable[[Progress], None] | None = None,
    max_generations: int = 1000,
    search: Search = "local",
    popsize: int = POPSIZE,
    spread: float = LOCAL_SPREAD,
    mutation: float | tuple[float, float] = (0.5, 1.0),
    recombination: float = RECOMBINATION,
) -> FitResult:
    """The parameters in `bounds` that minimise `loss` on `rows`; the others stay the profile's.

    Each row runs `runs` times, or with `max_runs` as many as `runs_for_noise` asks of the
    profile's own scatter (a pilot evaluation), up to max_runs; the rows in `means_only` count in
    the loss by their means over the power levels only (`score`). `global` spreads the first
    population over the whole bounds (latin hypercube), `local` within LOCAL_SPREAD of the
    profile's values; either way the profile's values are a member."""
    from scipy.optimize import (
        Bounds,
        differential_evolution,
    )  # here: every `lejon` command would pay its import

    check_rows(profile, rows)
    names = list(bounds)
    start = {n: float(min(max(getattr(profile.sim, n), bounds[n][0]), bounds[n][1])) for n in names}
    x0 = np.array([start[n] for n in names])
    lo, hi = np.array([bounds[n][0] for n in names]), np.array([bounds[n][1] for n in names])
    counts = [runs] * len(rows)
    if max_runs is not None and max_runs > runs:
        pilot = simulate_table(with_parameters(profile, start), rows, runs)
        counts = runs_for_noise(pilot, rows, runs, max_runs)
    init: Literal["latinhypercube"] | npt.NDArray[np.float64] = "latinhypercube"
    if search == "local":
        size = max(5, popsize * len(names))
        unit = np.random.default_rng(seed).uniform(-1.0, 1.0, (size, len(names)))
        near = np.clip(x0 + unit * spread * (hi - lo), lo, hi)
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
            simulated = simulate_table(with_parameters(profile, values), rows, counts)
            value = loss(rows, residuals(rows, simulated), means_only)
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
        popsize=popsize,
        mutation=mutation,
        recombination=recombination,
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
        counts,
    )
