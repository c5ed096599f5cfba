"""The drift controllers (report 1.3.4): each turns the drift error e into a power offset dP.

A controller is one small piece: the compensator (the discrete PID of eq. 1.2.12, or none) and
the gain K_r that scales its output u into power levels, dP = K_r · u. How dP moves the motors
(Algorithm 1 for DD, the secondary motor for DDD) is the drive's business, in `actuation`.
Every array has shape (N,): one implementation steps one robot or a batch.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np

from lejon_bus.kinematics import FloatArray
from schemas.profile import ControllerName, DriveParameters, Pid, Steerer2006
from services.codes import BoolArray
from services.steerer.controllers.lejon import LejonController

CONCEPT_PID = Pid(kp=1.0, ki=0.57, kd=0.15)
"""Table 1.7: the PID constants of the 2006 report's MuPAD simulation of the PPT1 concept."""


@dataclass
class PidState:
    """The PID's memory per robot: Σ e(i) and e(k−1) (eq. 1.2.12, e(0) = 0)."""

    integral: FloatArray
    previous: FloatArray

    @classmethod
    def zeros(cls, n: int) -> PidState:
        return cls(np.zeros(n), np.zeros(n))


def pid_step(pid: Pid, error: FloatArray, state: PidState, mask: BoolArray) -> FloatArray:
    """u(k) = K_p e(k) + K_i Σ_{i≤k} e(i) + K_d Δe(k) (eq. 1.2.12); memory moves only where mask."""
    integral = state.integral + error
    u = pid.kp * error + pid.ki * integral + pid.kd * (error - state.previous)
    state.integral = np.where(mask, integral, state.integral)
    state.previous = np.where(mask, error, state.previous)
    return np.asarray(u, dtype=np.float64)


class Controller(Protocol):
    @property
    def name(self) -> ControllerName: ...

    def offset(
        self, error: FloatArray, state: PidState, operating_power: FloatArray, mask: BoolArray
    ) -> FloatArray:
        """dP in power levels (float, before rounding) for the drift error e of eq. 1.3.2."""
        ...


@dataclass(frozen=True)
class OpenLoop:
    """The LeJOS RotationNavigator (baseline of tables 4.2/4.4): no drift control at all."""

    name: ControllerName = "open-loop"

    def offset(
        self, error: FloatArray, state: PidState, operating_power: FloatArray, mask: BoolArray
    ) -> FloatArray:
        return np.zeros_like(error)


def linear_gain(profile: DriveParameters) -> float:
    """K_r of a linear plant through the velocity vector's ends: Δp/Δv (levels per tick/time base)."""
    dv = profile.velocity_vector[-1] - profile.velocity_vector[0]
    return (profile.power_max - profile.power_min) / dv if dv > 0 else 1.0


@dataclass(frozen=True)
class Lejon2006:
    """The 2006 report's implemented controller (remark 1.3.2): one PID with the profile's constants
    (DIDI {1.56, 0.48, 0.8}, appendix A) and a linear plant model, K_r = Δp/Δv. `reading` is how
    the 2006 Steerer set up and ended a figure where the report leaves it open (the profile's
    `[steerer2006]`); the engine applies it."""

    pid: Pid
    k_r: float
    reading: Steerer2006 = field(default_factory=Steerer2006)
    name: ControllerName = "lejon2006"

    @classmethod
    def of(cls, profile: DriveParameters) -> Lejon2006:
        return cls(profile.pid, linear_gain(profile), profile.steerer2006)

    def offset(
        self, error: FloatArray, state: PidState, operating_power: FloatArray, mask: BoolArray
    ) -> FloatArray:
        return self.k_r * pid_step(self.pid, error, state, mask)


def ppt1_gain(profile: DriveParameters, power: FloatArray) -> FloatArray:
    """K_r|p ≈ 1/v'(p) = K_r0 · e^{p/T_1} (eq. 1.3.5), v in ticks per the profile's time base.

    v'(p) = K_s/T_1 · (1 − T_v/T_1) · e^{−p/T_1} from eq. 1.3.4, K_s rescaled from its own period.
    """
    m = profile.ppt1
    ks = m.ks * profile.time_base_ms / m.ks_time_base_ms
    k_r0 = m.t1 / (ks * (1.0 - m.tv / m.t1))
    return np.asarray(k_r0 * np.exp(np.asarray(power, dtype=np.float64) / m.t1), dtype=np.float64)


@dataclass(frozen=True)
class Ppt1Controller:
    """The 2006 report's concept controller (1.3.4): the PID of table 1.7 with K_r scheduled from the
    PPT1 plant at the regulated motor's operating point (eq. 1.3.5)."""

    profile: DriveParameters
    pid: Pid = CONCEPT_PID
    name: ControllerName = "ppt1"

    def offset(
        self, error: FloatArray, state: PidState, operating_power: FloatArray, mask: BoolArray
    ) -> FloatArray:
        return ppt1_gain(self.profile, operating_power) * pid_step(self.pid, error, state, mask)


def make_controller(
    profile: DriveParameters, name: ControllerName | None = None
) -> Controller | LejonController:
    """The controller by name; None is the profile's own."""
    chosen = name or profile.controller
    if chosen == "lejon":
        return LejonController(profile)
    if chosen == "open-loop":
        return OpenLoop()
    if chosen == "lejon2006":
        return Lejon2006.of(profile)
    if chosen == "ppt1":
        return Ppt1Controller(profile)
    raise ValueError(f"controller: unknown controller {chosen!r}")
