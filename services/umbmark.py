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
more than the 20 % of a typical |E_b − 1| of 3‰ (docs/calibration.md).

The *exact* estimate (`exact_geometry`, the default): each run's figures as the odometry measured
them (one arc per figure: its path length and heading change), each wheel's travel rescaled by a
hypothesised E_d (mean diameter kept) and the heading by E_b, composed exactly: the predicted
return error of every run, in x and y. E_d and E_b are the least-squares fit of these to the
measured ones (scipy's `least_squares`), which holds for any controller and any odometric path
(turns that overshoot, legs that end a tick off) and for large errors alike.

The correction keeps the mean diameter: c_L = 2 / (E_d + 1), c_R = 2 / (1/E_d + 1), the axle
becomes E_b · b. E_max,syst = max(|cg_cw|, |cg_ccw|) measures what is left. Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import msgspec
import numpy as np

from lejon_bus.figures import compose, relative
from lejon_bus.kinematics import FloatArray, arc_step
from lejon_bus.navigation import Frame
from schemas.common import Pose
from schemas.figures import Figure, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services.harness import simulate

Direction = Literal["cw", "ccw"]
DIRECTIONS: tuple[Direction, Direction] = ("cw", "ccw")
Point = tuple[float, float]
Run = tuple[Pose, ...]
"""One run's figures as the odometry measured them, each relative to where it started."""
Method = Literal["exact", "formulas"]
METHODS: tuple[Method, Method] = ("exact", "formulas")


def square(side_cm: float, direction: Direction, power: int | None = None) -> list[Figure]:
    """One run: four legs, each followed by a 90° point turn (right for `cw`, left for `ccw`),
    without MoveMentor's correction moves: UMBmark's formulas assume the figures driven as
    commanded, each from where the last one ended (`frame = "figure"`, FRAME)."""
    turn = -90.0 if direction == "cw" else 90.0
    leg, corner = Translate(side_cm, power=power, correct=False), Rotate(turn, power=power, correct=False)
    return [f for _ in range(4) for f in (leg, corner)]


FRAME: Frame = "figure"
"""The frame UMBmark's paths are driven in, over the bus and in process."""


def return_error(truth_start: Pose, truth_end: Pose, odometry_start: Pose, odometry_end: Pose) -> Point:
    """ε = absolute − calculated end position, both relative to the run's start pose."""
    true = relative(truth_start, truth_end)
    calc = relative(odometry_start, odometry_end)
    return true.x_cm - calc.x_cm, true.y_cm - calc.y_cm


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


def _arcs(runs: Sequence[Run]) -> tuple[FloatArray, FloatArray]:
    """Each figure (R runs × F figures) as one arc: (path length cm, heading change rad), the
    inverse of the arc step (lejon_bus.kinematics.arc_step)."""
    a = np.array([[(p.x_cm, p.y_cm, p.theta_deg) for p in run] for run in runs], dtype=np.float64)
    dtheta = np.radians(a[..., 2])
    half = dtheta / 2.0
    along = a[..., 0] * np.cos(half) + a[..., 1] * np.sin(half)
    return along / np.sinc(half / np.pi), dtheta


def _ends(ds: FloatArray, dtheta: FloatArray) -> FloatArray:
    """The end positions (R, 2) of the runs' arcs composed from the origin, facing +x."""
    x, y, theta = np.zeros(ds.shape[0]), np.zeros(ds.shape[0]), np.zeros(ds.shape[0])
    for k in range(ds.shape[1]):
        x, y, theta = arc_step(x, y, theta, ds[:, k], dtheta[:, k])
    return np.stack([x, y], axis=1)


def predicted_errors(runs: Sequence[Run], axle_cm: float, e_d: float, e_b: float) -> FloatArray:
    """The return errors (R, 2) a robot with these E_d and E_b (relative to what the odometry
    computes with) makes on runs the odometry measured as `runs`: each wheel's travel
    s = ds ∓ dθ·b/2 scaled by c_L = 2/(E_d + 1), c_R = 2·E_d/(E_d + 1), the heading of the
    scaled travels over E_b·b (eq. 1.3.2), every figure an exact arc."""
    ds, dtheta = _arcs(runs)
    left, right = ds - dtheta * axle_cm / 2.0, ds + dtheta * axle_cm / 2.0
    c_left, c_right = 2.0 / (e_d + 1.0), 2.0 * e_d / (e_d + 1.0)
    true_ds = (left * c_left + right * c_right) / 2.0
    true_dtheta = (right * c_right - left * c_left) / (axle_cm * e_b)
    return _ends(true_ds, true_dtheta) - _ends(ds, dtheta)


@dataclass(frozen=True)
class ExactFit:
    """The exact estimate with its standard errors from the scatter of the runs about the fit
    (s²·(JᵀJ)⁻¹): how far the estimate may lie from the robot's E_d and E_b by chance alone."""

    e_d: float
    e_b: float
    e_d_sd: float
    e_b_sd: float
    scatter_cm: float
    """The runs' return errors about the fitted ones: rms per coordinate."""


def exact_geometry(result: Umbmark) -> ExactFit:
    """(E_d, E_b) whose `predicted_errors` fit the measured return errors of all runs, x and y,
    in the least-squares sense (nearly linear near (1, 1), where it starts)."""
    from scipy.optimize import least_squares  # 0.3 s to import: only an estimate pays it

    runs = (*result.cw_figures, *result.ccw_figures)
    if len(result.cw_figures) != len(result.cw) or len(result.ccw_figures) != len(result.ccw):
        raise ValueError("the exact estimate needs each run's figures (cw_figures, ccw_figures)")
    measured = np.array([*result.cw, *result.ccw], dtype=np.float64)

    def residuals(p: FloatArray) -> FloatArray:
        return (predicted_errors(runs, result.axle_cm, float(p[0]), float(p[1])) - measured).ravel()

    fit = least_squares(residuals, np.ones(2), x_scale=1e-3, xtol=1e-12, ftol=1e-12, gtol=1e-12)
    dof = fit.fun.size - 2
    variance = float(fit.fun @ fit.fun) / dof if dof > 0 else math.nan
    jac = np.asarray(fit.jac, dtype=np.float64)  # dense: the default '2-point' Jacobian
    try:
        sd = np.sqrt(np.diag(np.linalg.inv(jac.T @ jac)) * variance)
    except np.linalg.LinAlgError:
        sd = np.full(2, math.nan)
    return ExactFit(float(fit.x[0]), float(fit.x[1]), float(sd[0]), float(sd[1]), math.sqrt(variance))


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
) -> Umbmark:
    """UMBmark on the in-process harness: one robot drives `runs` squares clockwise, then `runs`
    counter-clockwise, in one path (as `lejon umbmark` drives them through the daemon);
    `stream` > 0: the same robot on other slip noise (another day's runs)."""
    runs_of = [d for d in DIRECTIONS for _ in range(runs)]
    path = [f for d in runs_of for f in square(side_cm, d, power)]
    result = simulate(
        profile, path, seed=seed, noise=noise, controller=controller, frame=FRAME, stream=stream
    )
    errors: dict[Direction, list[Point]] = {"cw": [], "ccw": []}
    figures: dict[Direction, list[Run]] = {"cw": [], "ccw": []}
    for k, direction in enumerate(runs_of):
        truth = odometry = Pose()
        run = result.figures[8 * k : 8 * (k + 1)]
        for fig in run:
            truth, odometry = compose(truth, fig.truth), compose(odometry, fig.odometry)
        errors[direction].append(return_error(Pose(), truth, Pose(), odometry))
        figures[direction].append(tuple(fig.odometry for fig in run))
    axle = profile.axle_effective_cm or profile.axle_cm
    return Umbmark(
        side_cm,
        axle,
        tuple(errors["cw"]),
        tuple(errors["ccw"]),
        tuple(figures["cw"]),
        tuple(figures["ccw"]),
    )
