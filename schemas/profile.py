"""The robot profile (seed 3.3.1 `DriveParameters`, appendix A), as shipped in TOML files."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.common import NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt

ControllerName = Literal["open-loop", "lejon2006", "ppt1"]
DriveType = Literal["dd", "ddd"]


class Pid(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Constants of the discrete drift PID (eq. 1.2.12)."""

    kp: float
    ki: float
    kd: float


class Ppt1(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Plant model v(p) = K_s [1 − (1 − T_v/T_1) e^{−p/T_1}] (eq. 1.3.4, table 1.6)."""

    t1: PositiveFloat
    tv: NonNegativeFloat
    ks: PositiveFloat
    ks_time_base_ms: PositiveInt = 200
    """K_s is measured per this period (DIDI: 15.3 ticks per 200 ms)."""


class Ports(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Where motors and rotation sensors plug in (appendix A); used by a hardware bridge."""

    motor_left: str = "C"
    motor_right: str = "A"
    sensor_left: str = "S3"
    sensor_right: str = "S1"


class SimParameters(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Physical parameters of the simulated robot (rcx-sim); every one measurable on a robot."""

    internal_step_ms: Annotated[float, msgspec.Meta(gt=0, le=5)] = 5.0


class DriveParameters(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Everything lejON needs to know about one robot."""

    name: str
    drive: DriveType
    ticks_nominal: PositiveInt
    """TICKS nominal of the rotation sensor per turn of its shaft (seed 1.2.2)."""
    axle_cm: PositiveFloat
    """l: distance between the wheels' contact points."""
    wheel_diameter_cm: PositiveFloat
    gear_teeth: tuple[PositiveInt, PositiveInt]
    """N:M gear from wheel axle to sensor shaft; N_G = N/M (eq. 1.2.5)."""
    sensors_count_backward: bool
    motors_reversed: bool
    """True when wheels and motors rotate in opposite directions (appendix A)."""
    time_base_ms: PositiveInt
    max_ticks_per_time_base: PositiveInt
    power_min: NonNegativeInt
    power_max: PositiveInt
    velocity_vector: list[NonNegativeFloat]
    """Ticks per time base at each power level power_min..power_max (seed 4.1, listing A.1)."""
    pid: Pid
    ppt1: Ppt1
    controller: ControllerName = "lejon2006"
    ports: Ports = Ports()
    sim: SimParameters = SimParameters()

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("name: must not be empty")
        if self.power_max <= self.power_min:
            raise ValueError("power_max: must be greater than power_min")
        levels = self.power_max - self.power_min + 1
        if len(self.velocity_vector) != levels:
            raise ValueError(
                f"velocity_vector: must have one entry per power level "
                f"({levels} for {self.power_min}..{self.power_max}), got {len(self.velocity_vector)}"
            )
        if any(b < a for a, b in zip(self.velocity_vector, self.velocity_vector[1:], strict=False)):
            raise ValueError("velocity_vector: must not decrease with the power level")
        if max(self.velocity_vector) <= 0:
            raise ValueError("velocity_vector: must have a positive entry")
