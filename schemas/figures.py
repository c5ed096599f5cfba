"""Figures (seed 1.3.3, tables 1.3–1.5): what a client asks the robot to drive.

Profile-independent rules (finite, non-zero, power not negative) are checked here, when a
figure is built or decoded; the rules that depend on the robot (radius >= l/2, power within the
profile's levels) are checked by `lejon_bus.figures.plan`.
"""

from __future__ import annotations

import msgspec

from schemas.common import NonNegativeInt, require_finite


class Translate(msgspec.Struct, frozen=True, tag="translate", tag_field="type", forbid_unknown_fields=True):
    """Drive straight; a negative distance drives backwards (beyond the seed)."""

    distance_cm: float
    power: NonNegativeInt | None = None

    def __post_init__(self) -> None:
        require_finite(distance_cm=self.distance_cm)
        if self.distance_cm == 0:
            raise ValueError("distance_cm: must not be zero")


class Rotate(msgspec.Struct, frozen=True, tag="rotate", tag_field="type", forbid_unknown_fields=True):
    """Point rotation; positive = left (counter-clockwise), as the seed's θ."""

    angle_deg: float
    power: NonNegativeInt | None = None

    def __post_init__(self) -> None:
        require_finite(angle_deg=self.angle_deg)
        if self.angle_deg == 0:
            raise ValueError("angle_deg: must not be zero")


class Curve(msgspec.Struct, frozen=True, tag="curve", tag_field="type", forbid_unknown_fields=True):
    """Arc of constant radius; positive angle = left curve."""

    radius_cm: float
    angle_deg: float
    power: NonNegativeInt | None = None

    def __post_init__(self) -> None:
        require_finite(radius_cm=self.radius_cm, angle_deg=self.angle_deg)
        if self.radius_cm <= 0:
            raise ValueError("radius_cm: must be greater than zero")
        if self.angle_deg == 0:
            raise ValueError("angle_deg: must not be zero")


Figure = Translate | Rotate | Curve
"""A figure on the wire: a JSON object tagged by `type`."""

FigurePath = list[Figure]
"""A path file: a JSON list of figures."""
