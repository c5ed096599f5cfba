"""Odometric pose from wheel tick increments (report 1.3.2), for one robot or a batch of N.

Ticks here are signed travel ticks of each wheel (forward positive), after the rotation
sensors' counting direction has been applied.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum

import numpy as np

from lejon_bus.kinematics import Constants, FloatArray, arc_step


class OdometryMethod(StrEnum):
    SEED = "seed"
    """Exactly as the 2006 report writes 1.3.2: x(n) = Σ ds(i) cos θ(i), with the heading after the step."""
    ARC = "arc"
    """Exact arc per sample (constant v, ω in between): the better default."""


@dataclass(frozen=True)
class PoseArrays:
    """Pose of N robots (or one, shape ()): x, y in cm, θ in radians, unwrapped."""

    x: FloatArray
    y: FloatArray
    theta: FloatArray

    @classmethod
    def zeros(cls, n: int | None = None) -> PoseArrays:
        shape: tuple[int, ...] = () if n is None else (n,)
        return cls(np.zeros(shape), np.zeros(shape), np.zeros(shape))


def increments(
    d_left: FloatArray | float, d_right: FloatArray | float, constants: Constants
) -> tuple[FloatArray, FloatArray]:
    """ds = (dT_r + dT_l)/(2 TPC), dθ = (dT_r − dT_l)/(l · TPC) (report 1.3.2); each wheel's ticks
    weighted by its diameter / the nominal one (per-wheel TPC, UMBmark; 1.0 by default)."""
    left = np.asarray(d_left, dtype=np.float64) * constants.left_scale
    right = np.asarray(d_right, dtype=np.float64) * constants.right_scale
    ds = (right + left) / (2.0 * constants.tpc)
    dtheta = (right - left) / (constants.axle_cm * constants.tpc)
    return ds, dtheta


def odometry_step(
    pose: PoseArrays,
    d_left: FloatArray | float,
    d_right: FloatArray | float,
    constants: Constants,
    method: OdometryMethod = OdometryMethod.ARC,
) -> PoseArrays:
    """The pose after one sample's tick increments."""
    ds, dtheta = increments(d_left, d_right, constants)
    if method is OdometryMethod.SEED:
        theta = pose.theta + dtheta
        return PoseArrays(pose.x + ds * np.cos(theta), pose.y + ds * np.sin(theta), theta)
    return PoseArrays(*arc_step(pose.x, pose.y, pose.theta, ds, dtheta))
