"""Kinematics of the differential drive and the odometric constants of the 2006 report's 1.2.1–1.2.10.

Angles inside the maths are radians; the wire and the user see degrees.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import numpy.typing as npt

from schemas.profile import DriveParameters

T = TypeVar("T")

FloatArray = npt.NDArray[np.float64]


def ticks_effective(ticks_nominal: float, gear_ratio: float) -> float:
    """TICKS# = N_G · TICKS nominal (eq. 1.2.5)."""
    return gear_ratio * ticks_nominal


def ticks_per_cm(ticks_eff: float, wheel_diameter_cm: float) -> float:
    """TPC = TICKS# / (π d) (eq. 1.2.6)."""
    return ticks_eff / (math.pi * wheel_diameter_cm)


def differential_ticks_per_degree(axle_cm: float, tpc: float) -> float:
    """DTPD = π l / 180 · TPC (eq. 1.2.7): tick difference per degree of heading in a curve."""
    return math.pi * axle_cm / 180.0 * tpc


def ticks_per_degree(axle_cm: float, tpc: float) -> float:
    """TPD = π l / 360 · TPC (eq. 1.2.8): ticks of each wheel per degree of point rotation."""
    return math.pi * axle_cm / 360.0 * tpc


@dataclass(frozen=True)
class Constants:
    """The derived odometric constants of one profile (report 1.2.2, 1.2.3)."""

    axle_cm: float
    """The axle the navigator computes with: the profile's effective axle, or the nominal one."""
    ticks_effective: float
    tpc: float
    dtpd: float
    tpd: float
    left_scale: float = 1.0
    right_scale: float = 1.0
    """A wheel's diameter / the nominal one (UMBmark's correction; 1.0 unless the profile gives
    per-wheel diameters): its TPC is tpc / scale, its travel per tick scale / tpc."""

    @property
    def tpc_left(self) -> float:
        return self.tpc / self.left_scale

    @property
    def tpc_right(self) -> float:
        return self.tpc / self.right_scale

    @property
    def q_s_cm(self) -> float:
        """q_s = 1/TPC (eq. 1.2.9): path quantisation of one tick."""
        return 1.0 / self.tpc

    @property
    def q_theta_curve_deg(self) -> float:
        """q_θ = 1/DTPD in a curve (eq. 1.2.10)."""
        return 1.0 / self.dtpd

    @property
    def q_theta_rotate_deg(self) -> float:
        """q_θ = 1/TPD in a point rotation (eq. 1.2.10): twice the curve's (remark 1.2.1)."""
        return 1.0 / self.tpd

    @classmethod
    def of(cls, profile: DriveParameters) -> Constants:
        """The profile's constants, computed once per profile object (a profile is frozen): a
        batch plans every leg of thousands of robots with them."""
        return _constants_of(profile)

    @classmethod
    def _of(cls, profile: DriveParameters) -> Constants:
        gear = profile.gear_teeth[0] / profile.gear_teeth[1]
        eff = ticks_effective(profile.ticks_nominal, gear)
        d = profile.wheel_diameter_cm
        tpc = ticks_per_cm(eff, d)
        axle = profile.axle_effective_cm or profile.axle_cm
        return cls(
            axle_cm=axle,
            ticks_effective=eff,
            tpc=tpc,
            dtpd=differential_ticks_per_degree(axle, tpc),
            tpd=ticks_per_degree(axle, tpc),
            left_scale=(profile.wheel_diameter_left_cm or d) / d,
            right_scale=(profile.wheel_diameter_right_cm or d) / d,
        )

    def derived(self) -> dict[str, float]:
        """The `derived` block of `lejon profile --json`."""
        return {
            "ticks_effective": self.ticks_effective,
            "tpc": self.tpc,
            "dtpd": self.dtpd,
            "tpd": self.tpd,
            "q_s_cm": self.q_s_cm,
            "q_theta_curve_deg": self.q_theta_curve_deg,
            "q_theta_rotate_deg": self.q_theta_rotate_deg,
        }


def per_profile(compute: Callable[[DriveParameters], T]) -> Callable[[DriveParameters], T]:
    """`compute` once per profile object (a profile is frozen): what a batch derives from its
    profile for every leg of thousands of robots. Keyed by the id of the profile, which the
    entry keeps alive (so the id is not reused); at most `PER_PROFILE_MAX` profiles are kept.
    `clear_per_profile` empties every such cache (a mutation run clears them before each test, so
    that each test is seen to call what it uses)."""
    known: dict[int, tuple[DriveParameters, T]] = {}
    _PER_PROFILE_CACHES.append(known)

    def cached(profile: DriveParameters) -> T:
        hit = known.get(id(profile))
        if hit is not None and hit[0] is profile:
            return hit[1]
        if len(known) >= PER_PROFILE_MAX:
            known.clear()
        value = compute(profile)
        known[id(profile)] = (profile, value)
        return value

    return cached


PER_PROFILE_MAX = 64
_PER_PROFILE_CACHES: list[dict[int, Any]] = []


def clear_per_profile() -> None:
    """Forget every profile's derived values (`per_profile`)."""
    for known in _PER_PROFILE_CACHES:
        known.clear()


_constants_of = per_profile(Constants._of)


def icc_radius(v_left: float, v_right: float, axle_cm: float) -> float:
    """R = l/2 · (v_r + v_l)/(v_r − v_l) (eq. 1.2.2); infinite for a straight line."""
    if v_right == v_left:
        return math.inf
    return axle_cm / 2.0 * (v_right + v_left) / (v_right - v_left)


def angular_velocity(v_left: FloatArray | float, v_right: FloatArray | float, axle_cm: float) -> FloatArray:
    """ω = (v_r − v_l)/l (eq. 1.2.2)."""
    return np.asarray((np.asarray(v_right) - np.asarray(v_left)) / axle_cm, dtype=np.float64)


def reference_velocity(v_left: FloatArray | float, v_right: FloatArray | float) -> FloatArray:
    """v = (v_l + v_r)/2 of the axle midpoint (eq. 1.2.3)."""
    return np.asarray((np.asarray(v_left) + np.asarray(v_right)) / 2.0, dtype=np.float64)


def arc_step(
    x: FloatArray, y: FloatArray, theta: FloatArray, ds: FloatArray, dtheta: FloatArray
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Exact integral of eq. 1.2.4 over a step of constant v and ω: a circular arc.

    ds is the midpoint's path length and dtheta the heading change (radians). Near dtheta = 0
    the chord formula's sin(dθ/2)/(dθ/2) is taken from numpy's sinc, so there is no branch.
    """
    half = dtheta / 2.0
    chord = ds * np.sinc(half / np.pi)
    mid = theta + half
    return x + chord * np.cos(mid), y + chord * np.sin(mid), theta + dtheta
