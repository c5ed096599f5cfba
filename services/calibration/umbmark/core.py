"""UMBmark (Borenstein & Feng 1996): a robot's systematic odometry errors from a bidirectional square.

The robot drives a square of side L, n times clockwise (right turns) and n times counter-clockwise
(left turns), starting each run facing +x. After each run the return position error is
ε = (x_abs − x_calc, y_abs − y_calc): where the robot really is minus where its odometry believes
it is, relative to the run's start. Two systematic errors dominate (type A and B of the paper):

- E_b, the effective axle over the nominal one: every 90° turn comes out 90° − α; it moves the
  centres of gravity of both directions the same way in x.
- E_d = D_R / D_L, the ratio of the wheel diameters: every straight leg curves by β; it moves them
  opposite ways in x.

The paper's closed-form estimate (`Umbmark.e_d`, `Umbmark.e_b`, the *formulas*): with the centres
of gravity x_cw, x_ccw of the n return errors of each direction, α = (x_cw + x_ccw) / (−4L),
β = (x_cw − x_ccw) / (−4L) (radians), R = (L/2) / sin(β/2), E_d = (R + b/2) / (R − b/2),
E_b = 90° / (90° − α). It is first order, uses x only, and assumes the odometry drove a perfect
square; on the simulated robots without slip it misses E_b by up to 1.5‰ (NXT) and 11‰ (DIDI),
more than the 20 % of a typical |E_b − 1| of 3‰ (docs/tools/umbmark.md).

The *exact* estimate (`exact_geometry`, the default): each run's figures as the odometry measured
them (one arc per figure: its path length and heading change), each wheel's travel rescaled by a
hypothesised E_d (mean diameter kept) and the heading by E_b, composed exactly: the predicted
return error of every run, in x, y and θ. E_d and E_b are the least-squares fit of these to the
measured ones (scipy's `least_squares`), which holds for any controller and any odometric path
(turns that overshoot, legs that end a tick off) and for large errors alike.

What the estimate uses (`exact_geometry`, a weighted fit): every quantity a run gives. The squares'
return positions (x, y) and, where measured (`--measure truth`: `rcx/truth` has it), their return
headings θ; and *turn runs*: `laps` whole point rotations in one figure (`turn`), each direction
`turns` times, of which only the return heading counts. A turn in place is the better-conditioned
instrument for E_b: its heading error is −(E_b − 1)·360°·laps whatever E_d (the mean
diameter kept, c_L + c_R = 2), while the slip only scatters it as √laps and each lap costs a
fraction of a square (NXT: 0.9 s against 12.6 s); the square's corners are point turns too, so
the turn sees the same E_b. Each group of runs (the squares; the turns) is weighted by the
inverse of its own scatter about the fit, the variance of each of x, y[, θ] with the
counter-clockwise runs mirrored (y, θ → −y, −θ) and pooled with the clockwise ones, taken as the
long-run variance γ0 + 2·γ1 of the chained runs (each run starts where the last ended, so an end's
tick quantisation is the next run's start and cancels in their sum: DIDI's 16-tick sensors make
the turns' heading errors of consecutive runs correlate by −0.2…−0.6), refitted until the
weights settle (feasible generalised least squares). The turns start after an unmeasured
`WARM_UP_DEG` turn in their direction, which takes up the gear play (DIDI: 1.15 ticks of play on
each reversing wheel can turn the robot up to ~10° before the sensors count).

The correction keeps the mean diameter: c_L = 2 / (E_d + 1), c_R = 2 / (1/E_d + 1), the axle
becomes E_b · b. E_max,syst = max(|cg_cw|, |cg_ccw|) measures what is left. Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import msgspec
import numpy as np

from lejon_bus.figures import compose, relative
from lejon_bus.kinematics import FloatArray, arc_step
from schemas.common import Pose
from schemas.figures import Figure, Frame, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services.harness.lockstep import simulate

Direction = Literal["cw", "ccw"]
DIRECTIONS: tuple[Direction, Direction] = ("cw", "ccw")
Point = tuple[float, float]
Run = tuple[Pose, ...]
"""One run's figures as the odometry measured them, each relative to where it started."""
Method = Literal["exact", "formulas"]
WARM_UP_DEG = 90.0
"""The unmeasured point turn before each direction's turn runs: it takes up the gear play."""
WHOLE_TURN_DEG = 200.0
"""A figure turning further than this is a rotation in place whose path length its pose cannot
tell (a chord of whole laps is ~0): its arc keeps the chord as the path length (`_arcs`)."""
METHODS: tuple[Method, Method] = ("exact", "formulas")


def square(side_cm: float, direction: Direction, power: int | None = None) -> list[Figure]:
    """One run: four legs, each followed by a 90° point turn (right for `cw`, left for `ccw`),
    without MoveMentor's correction moves: UMBmark's formulas assume the figures driven as
    commanded, each from where the last one ended (`frame = "figure"`, FRAME)."""
    turn = -90.0 if direction == "cw" else 90.0
    leg, corner = Translate(side_cm, power=power, correct=False), Rotate(turn, power=power, correct=False)
    return [f for _ in range(4) for f in (leg, corner)]


def turn(laps: int, direction: Direction, power: int | None = None) -> Rotate:
    """One turn run: `laps` whole point rotations in one figure (right for `cw`), without
    MoveMentor's correction moves; one figure rather than `laps` saves every stop between them."""
    if laps < 1:
        raise ValueError(f"laps: must be at least 1, got {laps}")
    return Rotate((-360.0 if direction == "cw" else 360.0) * laps, power=power, correct=False)


def warm_up(direction: Direction, power: int | None = None) -> Rotate:
    """The unmeasured turn before a direction's turn runs (WARM_UP_DEG)."""
    return Rotate(-WARM_UP_DEG if direction == "cw" else WARM_UP_DEG, power=power, correct=False)


FRAME: Frame = "figure"
"""The frame UMBmark's paths are driven in, over the bus and in process."""


def return_error(truth_start: Pose, truth_end: Pose, odometry_start: Pose, odometry_end: Pose) -> Point:
    """ε = absolute − calculated end position, both relative to the run's start pose."""
    true = relative(truth_start, truth_end)
    calc = relative(odometry_start, odometry_end)
    return true.x_cm - calc.x_cm, true.y_cm - calc.y_cm


def heading_error(truth_start: Pose, truth_end: Pose, odometry_start: Pose, odometry_end: Pose) -> float:
    """ε_θ = absolute − calculated heading change over the run, degrees (unwrapped: both poses
    count whole turns)."""
    return (truth_end.theta_deg - truth_start.theta_deg) - (odometry_end.theta_deg - odometry_start.theta_deg)


def centre(points: Sequence[Point]) -> Point:
    if not points:
        raise ValueError("a centre of gravity needs at least one run")
    return sum(p[0] for p in points) / len(points), sum(p[1] for p in points) / len(points)


@dataclass(frozen=True)
class Umbmark:
    """The return errors of both directions and what Borenstein & Feng's formulas make of them."""

    side_cm: float
    axle_cm: float
    """The axle the odometry computed with (b in E_d's formula)."""
    cw: tuple[Point, ...]
    ccw: tuple[Point, ...]
    cw_figures: tuple[Run, ...] = ()
    """Each clockwise run's figures, odometric (`Run`); the exact estimate needs them."""
    ccw_figures: tuple[Run, ...] = ()
    cw_theta: tuple[float, ...] = ()
    """Each clockwise square's return heading error θ_abs − θ_calc (degrees); () unmeasured."""
    ccw_theta: tuple[float, ...] = ()
    turn_cw: tuple[float, ...] = ()
    """Each clockwise turn run's heading error (degrees, `heading_error`)."""
    turn_ccw: tuple[float, ...] = ()
    turn_cw_figures: tuple[Run, ...] = ()
    """Each clockwise turn run's figure(s), odometric."""
    turn_ccw_figures: tuple[Run, ...] = ()

    @property
    def cg_cw(self) -> Point:
        return centre(self.cw)

    @property
    def cg_ccw(self) -> Point:
        return centre(self.ccw)

    @property
    def e_max_syst_cm(self) -> float:
        """max(r_cw, r_ccw): the distance of the farther centre of gravity from the origin."""
        return max(math.hypot(*self.cg_cw), math.hypot(*self.cg_ccw))

    @property
    def alpha_rad(self) -> float:
        """Type A: each 90° turn came out 90° − α."""
        return (self.cg_cw[0] + self.cg_ccw[0]) / (-4.0 * self.side_cm)

    @property
    def beta_rad(self) -> float:
        """Type B: each straight leg curved by β (positive: to the left)."""
        return (self.cg_cw[0] - self.cg_ccw[0]) / (-4.0 * self.side_cm)

    @property
    def radius_cm(self) -> float:
        """The radius each leg curved on (infinite for β = 0)."""
        half = self.beta_rad / 2.0
        return math.inf if half == 0 else (self.side_cm / 2.0) / math.sin(half)

    @property
    def e_d(self) -> float:
        """D_R / D_L."""
        r, b = self.radius_cm, self.axle_cm
        return 1.0 if math.isinf(r) else (r + b / 2.0) / (r - b / 2.0)

    @property
    def e_b(self) -> float:
        """Effective axle / the axle the odometry computed with."""
        alpha_deg = math.degrees(self.alpha_rad)
        return 90.0 / (90.0 - alpha_deg)


def _both() -> dict[Direction, list[Any]]:
    return {"cw": [], "ccw": []}


@dataclass
class Collected:
    """Both directions' runs as they come in, the harness's (`simulate_umbmark`) and the daemon's
    (`lejon umbmark`) alike; `result` makes the `Umbmark` of them."""

    errors: dict[Direction, list[Point]] = field(default_factory=_both)
    thetas: dict[Direction, list[float]] = field(default_factory=_both)
    figures: dict[Direction, list[Run]] = field(default_factory=_both)
    turned: dict[Direction, list[float]] = field(default_factory=_both)
    turn_figures: dict[Direction, list[Run]] = field(default_factory=_both)

    def result(self, side_cm: float, axle_cm: float, heading: bool) -> Umbmark:
        """`heading` False: the squares' return headings were not measured."""
        e, f, t, u, g = self.errors, self.figures, self.thetas, self.turned, self.turn_figures
        return Umbmark(
            side_cm,
            axle_cm,
            tuple(e["cw"]),
            tuple(e["ccw"]),
            tuple(f["cw"]),
            tuple(f["ccw"]),
            tuple(t["cw"]) if heading else (),
            tuple(t["ccw"]) if heading else (),
            tuple(u["cw"]),
            tuple(u["ccw"]),
            tuple(g["cw"]),
            tuple(g["ccw"]),
        )


def _arcs(runs: Sequence[Run]) -> tuple[FloatArray, FloatArray]:
    """Each figure (R runs × F figures) as one arc: (path length cm, heading change rad), the
    inverse of the arc step (lejon_bus.kinematics.arc_step)."""
    a = np.array([[(p.x_cm, p.y_cm, p.theta_deg) for p in run] for run in runs], dtype=np.float64)
    dtheta = np.radians(a[..., 2])
    half = dtheta / 2.0
    along = a[..., 0] * np.cos(half) + a[..., 1] * np.sin(half)
    whole = np.abs(a[..., 2]) > WHOLE_TURN_DEG
    sinc = np.where(whole, 1.0, np.sinc(half / np.pi))
    return along / sinc, dtheta


def _ends(ds: FloatArray, dtheta: FloatArray) -> FloatArray:
    """The end poses (R, 3: x, y, θ rad) of the runs' arcs composed from the origin, facing +x."""
    x, y, theta = np.zeros(ds.shape[0]), np.zeros(ds.shape[0]), np.zeros(ds.shape[0])
    for k in range(ds.shape[1]):
        x, y, theta = arc_step(x, y, theta, ds[:, k], dtheta[:, k])
    return np.stack([x, y, theta], axis=1)


def predicted_poses(runs: Sequence[Run], axle_cm: float, e_d: float, e_b: float) -> FloatArray:
    """The return errors (R, 3: x cm, y cm, θ degrees) a robot with these E_d and E_b (relative
    to what the odometry computes with) makes on runs the odometry measured as `runs` (all of one
    length): each wheel's travel s = ds ∓ dθ·b/2 scaled by c_L = 2/(E_d + 1), c_R = 2·E_d/(E_d
    + 1), the heading of the scaled travels over E_b·b (eq. 1.3.2), every figure an exact arc.
    The x, y of the return error are in the run's start frame (`return_error`)."""
    ds, dtheta = _arcs(runs)
    left, right = ds - dtheta * axle_cm / 2.0, ds + dtheta * axle_cm / 2.0
    c_left, c_right = 2.0 / (e_d + 1.0), 2.0 * e_d / (e_d + 1.0)
    true_ds = (left * c_left + right * c_right) / 2.0
    true_dtheta = (right * c_right - left * c_left) / (axle_cm * e_b)
    error = _ends(true_ds, true_dtheta) - _ends(ds, dtheta)
    error[:, 2] = np.degrees(error[:, 2])
    return error


def predicted_errors(runs: Sequence[Run], axle_cm: float, e_d: float, e_b: float) -> FloatArray:
    """The return position errors (R, 2) of `predicted_poses`."""
    return predicted_poses(runs, axle_cm, e_d, e_b)[:, :2]


@dataclass(frozen=True)
class ExactFit:
    """The exact estimate with its standard errors ((JᵀWJ)⁻¹, W the groups' inverse scatter):
    how far the estimate may lie from the robot's E_d and E_b by chance alone."""

    e_d: float
    e_b: float
    e_d_sd: float
    e_b_sd: float
    scatter_cm: float
    """The squares' return positions about the fitted ones: rms per coordinate."""
    turn_scatter_deg: float = math.nan
    """The turn runs' heading errors about the fitted ones: rms (nan: no turns)."""
    square_theta_scatter_deg: float = math.nan
    """The squares' return headings about the fitted ones: rms (nan: not measured)."""


@dataclass(frozen=True)
class _Group:
    """Runs of one kind: their odometric figures, the measured errors (R, d) of the predicted
    columns `columns` (of x, y, θ), the mirror signs (R, d) that map a counter-clockwise run onto
    a clockwise one, and the chained blocks (start, stop) of consecutive runs."""

    runs: tuple[Run, ...]
    measured: FloatArray
    columns: tuple[int, ...]
    mirror: FloatArray
    blocks: tuple[tuple[int, int], ...]

    def residuals(self, axle_cm: float, e_d: float, e_b: float) -> FloatArray:
        predicted = predicted_poses(self.runs, axle_cm, e_d, e_b)[:, self.columns]
        return (predicted - self.measured) * self.mirror


VARIANCE_FLOOR = 1e-8
"""cm² or deg²: the least scatter a group is given (noise off, the fit is exact)."""
LONG_RUN_MIN_RUNS = 10
"""Fewer runs in a group: its scatter is Γ0 alone (a lag-1 covariance of a few runs is noise)."""


def scatter(residuals: FloatArray, blocks: Sequence[tuple[int, int]]) -> FloatArray:
    """The variances (a diagonal (d, d)) of a group's (mirrored) residuals about the fit, each
    coordinate's long-run variance γ0 + 2·γ1: γ1 the lag-1 covariance of consecutive runs within
    each chained block, both over the R − 1 runs; γ0 alone where that is not positive or the
    group has fewer than LONG_RUN_MIN_RUNS runs. The variance of a sum of n chained runs' errors
    is n·(γ0 + 2·γ1): what weighs a group's mean. No correlations between x, y and θ: weighted by
    the full covariance, the fit leaned on combinations of them the model gets less right, and its
    E_b was further off the simulator's (docs/tools/umbmark.md)."""
    r = residuals
    n, d = r.shape
    dof = max(n - 1, 1)
    gamma0 = np.einsum("ij,ij->j", r, r) / dof
    variance = gamma0
    if n >= LONG_RUN_MIN_RUNS:
        gamma1 = (
            sum(
                (np.einsum("ij,ij->j", r[a : b - 1], r[a + 1 : b]) for a, b in blocks if b - a > 1),
                np.zeros(d),
            )
            / dof
        )
        long_run = gamma0 + 2.0 * gamma1
        variance = np.where(long_run > VARIANCE_FLOOR, long_run, gamma0)
    return np.diag(variance + VARIANCE_FLOOR)


def _groups(result: Umbmark) -> list[_Group]:
    if len(result.cw_figures) != len(result.cw) or len(result.ccw_figures) != len(result.ccw):
        raise ValueError("the exact estimate needs each run's figures (cw_figures, ccw_figures)")
    n_cw, n_ccw = len(result.cw), len(result.ccw)
    heading = bool(result.cw_theta or result.ccw_theta)
    if heading and (len(result.cw_theta) != n_cw or len(result.ccw_theta) != n_ccw):
        raise ValueError("cw_theta, ccw_theta: one return heading per square run, or none")
    thetas = (*result.cw_theta, *result.ccw_theta) if heading else (0.0,) * (n_cw + n_ccw)
    rows = [(*p, *((t,) if heading else ())) for p, t in zip((*result.cw, *result.ccw), thetas, strict=True)]
    d = 3 if heading else 2
    flip = np.array([1.0, -1.0, -1.0][:d])
    mirror = np.vstack([np.ones((n_cw, d)), np.tile(flip, (n_ccw, 1))])
    groups = [
        _Group(
            (*result.cw_figures, *result.ccw_figures),
            np.array(rows, dtype=np.float64),
            (0, 1, 2)[:d],
            mirror,
            ((0, n_cw), (n_cw, n_cw + n_ccw)),
        )
    ]
    t_cw, t_ccw = len(result.turn_cw), len(result.turn_ccw)
    if len(result.turn_cw_figures) != t_cw or len(result.turn_ccw_figures) != t_ccw:
        raise ValueError("turn_cw_figures, turn_ccw_figures: each turn run's figures")
    if t_cw + t_ccw:
        groups.append(
            _Group(
                (*result.turn_cw_figures, *result.turn_ccw_figures),
                np.array([*result.turn_cw, *result.turn_ccw], dtype=np.float64)[:, None],
                (2,),
                np.array([1.0] * t_cw + [-1.0] * t_ccw)[:, None],
                ((0, t_cw), (t_cw, t_cw + t_ccw)),
            )
        )
    return groups


FGLS_ROUNDS = 3
"""Fits, each weighted by the scatter about the last (the first unweighted): enough to settle."""


def long_run_covariance(z: FloatArray, blocks: Sequence[tuple[int, int]]) -> FloatArray:
    """The full long-run covariance Γ0 + Γ1 + Γ1ᵀ (d, d) of a group's runs (R, d), Γ1 of
    consecutive runs within each chained block, both over R − 1; Γ0 alone where that is not
    positive definite or the group has fewer than LONG_RUN_MIN_RUNS runs."""
    n, d = z.shape
    dof = max(n - 1, 1)
    gamma0 = z.T @ z / dof
    if n >= LONG_RUN_MIN_RUNS:
        gamma1 = sum((z[a : b - 1].T @ z[a + 1 : b] for a, b in blocks if b - a > 1), np.zeros((d, d))) / dof
        long_run = gamma0 + gamma1 + gamma1.T
        if np.all(np.linalg.eigvalsh(long_run) > 0):
            return np.asarray(long_run, dtype=np.float64)
    return np.asarray(gamma0, dtype=np.float64)


def sandwich(
    jac: FloatArray,
    whiten: Sequence[FloatArray],
    raw: Sequence[FloatArray],
    blocks: Sequence[Sequence[tuple[int, int]]],
) -> FloatArray:
    """The covariance (2, 2) of the weighted estimate, A⁻¹·B·A⁻¹ with A = JᵀJ (J whitened, rows
    group by group, coordinate-major) and B = Σ_runs J_kᵀ·C·J_k, C the full long-run covariance of
    the group's whitened residuals: the weights leave out the correlations of x, y and θ, the
    standard errors must not (the same as (JᵀJ)⁻¹ when there are none)."""
    a_inv = np.linalg.inv(jac.T @ jac)
    b = np.zeros((2, 2))
    offset = 0
    for w, r, blk in zip(whiten, raw, blocks, strict=True):
        n, d = r.shape
        z = np.asarray(np.linalg.solve(w, r.T).T, dtype=np.float64)
        rows = jac[offset : offset + n * d].reshape(d, n, 2)
        c = long_run_covariance(z, blk)
        for k in range(n):  # J_kᵀ·C·J_k, J_k (d, 2) the run's rows
            b += rows[:, k, :].T @ c @ rows[:, k, :]
        offset += n * d
    return np.asarray(a_inv @ b @ a_inv, dtype=np.float64)


def exact_geometry(result: Umbmark, *, weighted: bool = True) -> ExactFit:
    """(E_d, E_b) whose `predicted_poses` fit the measured errors of all runs (the squares' x, y
    and θ where measured, the turns' θ) in the weighted least-squares sense, each group whitened
    by the Cholesky factor of its `scatter` (nearly linear near (1, 1), where it starts); the
    standard errors from the `sandwich`. `weighted=False`: one unweighted fit, its standard
    errors s²·(JᵀJ)⁻¹ (the estimate before the weights, for the squares' x, y alone: kept to
    compare)."""
    from scipy.optimize import least_squares  # 0.3 s to import: only an estimate pays it

    groups = _groups(result)
    axle = result.axle_cm
    whiten = [np.eye(len(g.columns)) for g in groups]

    def residuals(p: FloatArray) -> FloatArray:
        parts = [
            np.linalg.solve(w, g.residuals(axle, float(p[0]), float(p[1])).T).ravel()
            for g, w in zip(groups, whiten, strict=True)
        ]
        return np.concatenate(parts)

    x = np.ones(2)
    for _ in range(FGLS_ROUNDS if weighted else 0):
        fit = least_squares(residuals, x, x_scale=1e-3, xtol=1e-12, ftol=1e-12, gtol=1e-12)
        x = fit.x
        raw = [g.residuals(axle, float(x[0]), float(x[1])) for g in groups]
        whiten = [
            np.asarray(np.linalg.cholesky(scatter(r, g.blocks)), dtype=np.float64)
            for g, r in zip(groups, raw, strict=True)
        ]
    fit = least_squares(residuals, x, x_scale=1e-3, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    jac = np.asarray(fit.jac, dtype=np.float64)  # dense: the default '2-point' Jacobian
    raw = [g.residuals(axle, float(fit.x[0]), float(fit.x[1])) for g in groups]
    dof = fit.fun.size - 2
    try:
        if weighted:
            sd = np.sqrt(np.diag(sandwich(jac, whiten, raw, [g.blocks for g in groups])))
        else:
            variance = float(fit.fun @ fit.fun) / dof if dof > 0 else math.nan
            sd = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)) * variance)
    except np.linalg.LinAlgError:
        sd = np.full(2, math.nan)
    square = raw[0]
    return ExactFit(
        float(fit.x[0]),
        float(fit.x[1]),
        float(sd[0]),
        float(sd[1]),
        float(np.sqrt(np.mean(square[:, :2] ** 2))),
        float(np.sqrt(np.mean(raw[1] ** 2))) if len(raw) > 1 else math.nan,
        float(np.sqrt(np.mean(square[:, 2] ** 2))) if square.shape[1] == 3 else math.nan,
    )


def estimate(result: Umbmark, method: Method = "exact") -> tuple[float, float]:
    """(E_d, E_b) by the exact fit or by the paper's closed-form formulas."""
    if method == "formulas":
        return result.e_d, result.e_b
    fit = exact_geometry(result)
    return fit.e_d, fit.e_b


def corrected_geometry(
    profile: DriveParameters, result: Umbmark, method: Method = "exact"
) -> dict[str, float]:
    """The profile's wheel diameters and axle corrected by E_d and E_b (on top of any correction
    the profile already has): `wheel_diameter_left_cm`, `wheel_diameter_right_cm`, `axle_effective_cm`."""
    e_d, e_b = estimate(result, method)
    d = profile.wheel_diameter_cm
    left, right = profile.wheel_diameter_left_cm or d, profile.wheel_diameter_right_cm or d
    c_left, c_right = 2.0 / (e_d + 1.0), 2.0 / (1.0 / e_d + 1.0)
    axle = profile.axle_effective_cm or profile.axle_cm
    return {
        "wheel_diameter_left_cm": left * c_left,
        "wheel_diameter_right_cm": right * c_right,
        "axle_effective_cm": axle * e_b,
    }


def with_geometry(profile: DriveParameters, geometry: dict[str, float]) -> DriveParameters:
    return msgspec.structs.replace(profile, **geometry)


def simulate_umbmark(
    profile: DriveParameters,
    side_cm: float,
    runs: int,
    *,
    seed: int = 0,
    power: int | None = None,
    noise: bool = True,
    controller: ControllerName | None = None,
    stream: int = 0,
    turns: int = 0,
    laps: int = 1,
    heading: bool = True,
) -> Umbmark:
    """UMBmark on the in-process harness: one robot drives `runs` squares clockwise, then `runs`
    counter-clockwise, then (`turns` > 0) a warm-up and `turns` turn runs of `laps` laps in each
    direction, all in one path (as `lejon umbmark` drives them through the daemon); `heading`:
    the squares' return headings too (the truth has them); `stream` > 0: the same robot on other
    slip noise (another day's runs)."""
    runs_of = [d for d in DIRECTIONS for _ in range(runs)]
    path: list[Figure] = [f for d in runs_of for f in square(side_cm, d, power)]
    for d in DIRECTIONS if turns else ():
        path += [warm_up(d, power), *[turn(laps, d, power)] * turns]
    result = simulate(
        profile, path, seed=seed, noise=noise, controller=controller, frame=FRAME, stream=stream
    )
    collected = Collected()
    errors, thetas, figures = collected.errors, collected.thetas, collected.figures
    for k, direction in enumerate(runs_of):
        truth = odometry = Pose()
        run = result.figures[8 * k : 8 * (k + 1)]
        for fig in run:
            truth, odometry = compose(truth, fig.truth), compose(odometry, fig.odometry)
        errors[direction].append(return_error(Pose(), truth, Pose(), odometry))
        thetas[direction].append(heading_error(Pose(), truth, Pose(), odometry))
        figures[direction].append(tuple(fig.odometry for fig in run))
    turned, turn_figures = collected.turned, collected.turn_figures
    done = 8 * len(runs_of)
    for d in DIRECTIONS if turns else ():
        for fig in result.figures[done + 1 : done + 1 + turns]:  # after the warm-up
            turned[d].append(fig.truth.theta_deg - fig.odometry.theta_deg)
            turn_figures[d].append((fig.odometry,))
        done += 1 + turns
    axle = profile.axle_effective_cm or profile.axle_cm
    return collected.result(side_cm, axle, heading)
