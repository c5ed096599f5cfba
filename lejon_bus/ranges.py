"""The numeric ranges of a figure, derived from the robot profile: one place for every bound.

A figure that passes `check_figure` plans to whole tick targets the sensors can count: every
wheel at most `profile.counter_max` ticks (the RCX counts in a signed 16-bit word), and at least
one tick on the wheel that drives furthest, so nothing "finishes" without moving. Each wheel's
ticks are those `lejon_bus.figures.plan` targets (`wheel_ticks`: per-wheel TPC after a UMBmark
correction, the effective axle), so a figure is accepted exactly when it plans within the counter. Angles are
limited to `MAX_TURNS` turns. The comparisons are made on floats before any tick is rounded, so
no finite value (1e308 included) can overflow. `lejon_bus.figures.check` calls this, so the
drive-model, `lejon plan`, `lejon simulate` and the client's CLI all refuse the same way.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from lejon_bus.errors import InvalidInput
from lejon_bus.kinematics import Constants, per_profile
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.profile import DriveParameters

MAX_TURNS = 10
"""A ROTATE or a CURVE turns at most this many full turns (3600°) either way."""

MIN_TICKS = 0.5
"""The wheel that drives furthest must round to at least one tick (targets round half up)."""


@dataclass(frozen=True)
class Ranges:
    """The closed ranges of one profile's figure fields, as magnitudes (the sign picks a direction)."""

    counter_max: int
    distance_cm: tuple[float, float]
    """TRANSLATE: one tick to `counter_max` ticks."""
    rotate_deg: tuple[float, float]
    """ROTATE: one tick per wheel to the lower of `counter_max` ticks and `MAX_TURNS` turns."""
    radius_cm: tuple[float, float]
    """CURVE: half the axle (the inner wheel stands) to `counter_max` ticks of one wheel."""
    curve_deg: float
    """CURVE: the largest angle; the smallest is the one whose outer wheel drives one tick."""

    @classmethod
    def of(cls, profile: DriveParameters) -> Ranges:
        """The profile's ranges, computed once per profile object (a profile is frozen, and a
        batch checks the legs of thousands of robots against them)."""
        return _ranges_of(profile)

    @classmethod
    def _of(cls, profile: DriveParameters) -> Ranges:
        k = Constants.of(profile)
        top = float(profile.counter_max)
        turns = 360.0 * MAX_TURNS
        widest = max(1.0 / k.left_scale, 1.0 / k.right_scale)  # the wheel with the most ticks per cm
        return cls(
            counter_max=profile.counter_max,
            distance_cm=(MIN_TICKS / (k.tpc * widest), top / (k.tpc * widest)),
            rotate_deg=(MIN_TICKS / (k.tpd * widest), min(turns, top / (k.tpd * widest))),
            radius_cm=(profile.axle_cm / 2.0, top / k.tpc),
            curve_deg=turns,
        )

    def rules(self) -> dict[str, str]:
        """Each range in words, by field (for `lejon profile` and the documentation)."""
        d, r, c = self.distance_cm, self.rotate_deg, self.radius_cm
        return {
            "translate.distance_cm": f"{d[0]:.4g} to {d[1]:.6g} cm either way",
            "rotate.angle_deg": f"{r[0]:.4g} to {r[1]:.6g} degrees either way",
            "curve.radius_cm": f"{c[0]:.4g} to {c[1]:.6g} cm",
            "curve.angle_deg": f"up to {self.curve_deg:g} degrees either way, the outer wheel 1 to "
            f"{self.counter_max} ticks",
        }


_ranges_of = per_profile(Ranges._of)


def wheel_ticks(figure: Figure, profile: DriveParameters) -> tuple[float, float]:
    """(left, right): each wheel's travel in ticks, magnitudes before rounding, as `plan` targets
    them (tables 1.3–1.5; each wheel's TPC = TPC / its scale, UMBmark)."""
    k = Constants.of(profile)
    sl, sr = 1.0 / k.left_scale, 1.0 / k.right_scale
    if isinstance(figure, Translate):
        g = abs(figure.distance_cm * k.tpc)
        return g * sl, g * sr
    if isinstance(figure, Rotate):
        g = abs(figure.angle_deg * k.tpd)
        return g * sl, g * sr
    if isinstance(figure, Curve):
        r, l = figure.radius_cm, k.axle_cm
        arc = math.pi * abs(figure.angle_deg) / 180.0 * k.tpc
        if figure.angle_deg > 0:  # left curve: the left wheel is inner
            return abs((r - l / 2.0) * arc * sl), abs((r + l / 2.0) * arc * sr)
        return abs((r + l / 2.0) * arc * sl), abs((r - l / 2.0) * arc * sr)
    raise TypeError(f"figure: a goto is planned from its legs, got {figure!r}")


def check_figure(figure: Figure, profile: DriveParameters, field: str = "figure") -> None:
    """Refuse a figure outside its profile's ranges: InvalidInput names the field and the range."""
    ranges = Ranges.of(profile)
    if isinstance(figure, Translate):
        _within(f"{field}.distance_cm", abs(figure.distance_cm), ranges.distance_cm, "cm", ranges)
    elif isinstance(figure, Rotate):
        _within(f"{field}.angle_deg", abs(figure.angle_deg), ranges.rotate_deg, "degrees", ranges)
    elif isinstance(figure, Curve):
        _within(f"{field}.radius_cm", figure.radius_cm, ranges.radius_cm, "cm", ranges)
        _within(f"{field}.angle_deg", abs(figure.angle_deg), (0.0, ranges.curve_deg), "degrees", ranges)
        left, right = wheel_ticks(figure, profile)
        outer, inner = (right, left) if figure.angle_deg > 0 else (left, right)
        if not MIN_TICKS <= max(outer, inner) <= ranges.counter_max:
            raise InvalidInput(
                f"{field}.angle_deg",
                f"the outer wheel must drive 1 to {ranges.counter_max} ticks and the inner at most as "
                f"many, got {outer:.4g} and {inner:.4g} (radius {figure.radius_cm:g} cm, angle "
                f"{figure.angle_deg:g} degrees)",
            )


def check_goto(figure: Goto, field: str = "figure") -> None:
    """Refuse a goto whose heading is more than `MAX_TURNS` turns either way: a float that large
    has no meaningful remainder modulo 360° (1e308 would turn 116°, the rounding of its last
    digits), so no heading is taken from it. Its x and y are bounded by the legs they plan to."""
    if figure.theta_deg is not None:
        limit = 360.0 * MAX_TURNS
        if not -limit <= figure.theta_deg <= limit:
            raise InvalidInput(
                f"{field}.theta_deg",
                f"must be a heading from {-limit:g} to {limit:g} degrees ({MAX_TURNS} turns), "
                f"got {figure.theta_deg:g}",
            )


def _within(field: str, value: float, bounds: tuple[float, float], unit: str, ranges: Ranges) -> None:
    low, high = bounds
    if not low <= value <= high:
        raise InvalidInput(
            field,
            f"must be from {low:.4g} to {high:.6g} {unit} in magnitude (1 to {ranges.counter_max} "
            f"ticks of the rotation counter, at most {MAX_TURNS} turns), got {value:g}",
        )
