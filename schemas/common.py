"""Small value types shared by several messages."""

from __future__ import annotations

import math
from typing import Annotated

import msgspec

Finite = Annotated[float, msgspec.Meta(description="a finite number")]
NonNegativeInt = Annotated[int, msgspec.Meta(ge=0)]
PositiveInt = Annotated[int, msgspec.Meta(gt=0)]
PositiveFloat = Annotated[float, msgspec.Meta(gt=0)]
NonNegativeFloat = Annotated[float, msgspec.Meta(ge=0)]


def require_finite(**values: float) -> None:
    """Refuse NaN and infinity by field name (msgspec refuses them only at decode time)."""
    for name, value in values.items():
        if not math.isfinite(value):
            raise ValueError(f"{name}: must be a finite number")


class Pose(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A pose (x, y, θ) in cm and degrees; θ unwrapped, positive = counter-clockwise (report 1.2.1)."""

    x_cm: float = 0.0
    y_cm: float = 0.0
    theta_deg: float = 0.0

    def __post_init__(self) -> None:
        # the check without its keyword dict first: a batch builds a Pose per robot and leg
        if not (math.isfinite(self.x_cm) and math.isfinite(self.y_cm) and math.isfinite(self.theta_deg)):
            require_finite(x_cm=self.x_cm, y_cm=self.y_cm, theta_deg=self.theta_deg)


class WheelPair(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """One integer value per wheel, e.g. target ticks, directions or power levels."""

    left: int
    right: int
