"""UMBmark (Borenstein & Feng 1996): a robot's systematic odometry errors from a bidirectional square.

The robot drives a square of side L, n times clockwise (right turns) and n times counter-clockwise
(left turns), starting each run facing +x. After each run the return position error is
ε = (x_abs − x_calc, y_abs − y_calc): where the robot really is minus where its odometry believes
it is, relative to the run's start. Two systematic errors dominate (type A and B of the paper):

- E_b, the effective axle over the nominal one: every 90° turn comes out 90° − α; it moves the
  centres of gravity of both directions the same way in x.
- E_d = D_R / D_L, the ratio of the wheel diameters: every straight leg curves by β; it moves them
  opposite ways in x.

With the centres of gravity x_cw, x_ccw of the n return errors of each direction:
α = (x_cw + x_ccw) / (−4L), β = (x_cw − x_ccw) / (−4L) (radians), R = (L/2) / sin(β/2),
E_d = (R + b/2) / (R − b/2), E_b = 90° / (90° − α); the correction of the wheel diameters
keeps their mean: c_L = 2 / (E_d + 1), c_R = 2 / (1/E_d + 1), the axle becomes E_b · b.
E_max,syst = max(|cg_cw|, |cg_ccw|) measures what is left. The formulas are first order: an
iteration (UMBmark again with the corrected profile) takes out what remains. Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Literal

import msgspec

from lejon_bus.figures import compose, relative
from lejon_bus.navigation import Frame
from schemas.common import Pose
from schemas.figures import Figure, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services.harness import simulate

Direction = Literal["cw", "ccw"]
DIRECTIONS: tuple[Direction, Direction] = ("cw", "ccw")
Point = tuple[float, float]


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


def corrected_geometry(profile: DriveParameters, result: Umbmark) -> dict[str, float]:
    """The profile's wheel diameters and axle corrected by E_d and E_b (on top of any correction
    the profile already has): `wheel_diameter_left_cm`, `wheel_diameter_right_cm`, `axle_effective_cm`."""
    d = profile.wheel_diameter_cm
    left, right = profile.wheel_diameter_left_cm or d, profile.wheel_diameter_right_cm or d
    c_left, c_right = 2.0 / (result.e_d + 1.0), 2.0 / (1.0 / result.e_d + 1.0)
    axle = profile.axle_effective_cm or profile.axle_cm
    return {
        "wheel_diameter_left_cm": left * c_left,
        "wheel_diameter_right_cm": right * c_right,
        "axle_effective_cm": axle * result.e_b,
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
) -> Umbmark:
    """UMBmark on the in-process harness: one robot drives `runs` squares clockwise, then `runs`
    counter-clockwise, in one path (as `lejon umbmark` drives them through the daemon)."""
    runs_of = [d for d in DIRECTIONS for _ in range(runs)]
    path = [f for d in runs_of for f in square(side_cm, d, power)]
    result = simulate(profile, path, seed=seed, noise=noise, controller=controller, frame=FRAME)
    errors: dict[Direction, list[Point]] = {"cw": [], "ccw": []}
    for k, direction in enumerate(runs_of):
        truth = odometry = Pose()
        for fig in result.figures[8 * k : 8 * (k + 1)]:
            truth, odometry = compose(truth, fig.truth), compose(odometry, fig.odometry)
        errors[direction].append(return_error(Pose(), truth, Pose(), odometry))
    axle = profile.axle_effective_cm or profile.axle_cm
    return Umbmark(side_cm, axle, tuple(errors["cw"]), tuple(errors["ccw"]))
