"""Figures (report 1.3.3, tables 1.3–1.5): what a client asks the robot to drive.

Profile-independent rules (finite, non-zero, power not negative) are checked here, when a
figure is built or decoded; the rules that depend on the robot (radius >= l/2, power within the
profile's levels) are checked by `lejon_bus.figures.plan`.
"""

from __future__ import annotations

from typing import Literal

import msgspec

from schemas.common import NonNegativeInt, require_finite


class Translate(msgspec.Struct, frozen=True, tag="translate", tag_field="type", forbid_unknown_fields=True):
    """Drive straight; a negative distance drives backwards (beyond the 2006 report)."""

    distance_cm: float
    power: NonNegativeInt | None = None
    correct: bool | None = None
    """MoveMentor's correction moves after this figure; None: the profile's (on by default)."""

    def __post_init__(self) -> None:
        require_finite(distance_cm=self.distance_cm)
        if self.distance_cm == 0:
            raise ValueError("distance_cm: must not be zero")


class Rotate(msgspec.Struct, frozen=True, tag="rotate", tag_field="type", forbid_unknown_fields=True):
    """Point rotation; positive = left (counter-clockwise), as the 2006 report's θ."""

    angle_deg: float
    power: NonNegativeInt | None = None
    correct: bool | None = None
    """MoveMentor's correction moves after this figure; None: the profile's (on by default)."""

    def __post_init__(self) -> None:
        require_finite(angle_deg=self.angle_deg)
        if self.angle_deg == 0:
            raise ValueError("angle_deg: must not be zero")


class Curve(msgspec.Struct, frozen=True, tag="curve", tag_field="type", forbid_unknown_fields=True):
    """Arc of constant radius; positive angle = left curve."""

    radius_cm: float
    angle_deg: float
    power: NonNegativeInt | None = None
    correct: bool | None = None
    """MoveMentor's correction moves after this figure; None: the profile's (on by default)."""

    def __post_init__(self) -> None:
        require_finite(radius_cm=self.radius_cm, angle_deg=self.angle_deg)
        if self.radius_cm <= 0:
            raise ValueError("radius_cm: must be greater than zero")
        if self.angle_deg == 0:
            raise ValueError("angle_deg: must not be zero")


class Goto(msgspec.Struct, frozen=True, tag="goto", tag_field="type", forbid_unknown_fields=True):
    """Drive to a pose in the path's frame (the leJOS NXJ Navigator's goTo): turn to face it,
    drive to it, then turn to `theta_deg` when given. Planned from the pose the path has
    commanded before it (`lejon_bus.navigation.legs_of`)."""

    x_cm: float
    y_cm: float
    theta_deg: float | None = None
    power: NonNegativeInt | None = None
    correct: bool | None = None
    """MoveMentor's correction moves after this figure; None: the profile's (on by default)."""

    def __post_init__(self) -> None:
        require_finite(x_cm=self.x_cm, y_cm=self.y_cm)
        if self.theta_deg is not None:
            require_finite(theta_deg=self.theta_deg)


Figure = Translate | Rotate | Curve | Goto
"""A figure on the wire: a JSON object tagged by `type`."""

FigurePath = list[Figure]
"""A path file: a JSON list of figures."""

Frame = Literal["path", "figure"]
"""What a path's figures are relative to: path, the path's frame (each figure steered to its
commanded end pose, the composition of the commanded figures from the path's start); figure,
where the previous figure ended (the 2006 report's rule, 1.3.3)."""
