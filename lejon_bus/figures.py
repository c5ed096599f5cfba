"""Figures → steering parameters (the report's tables 1.3–1.5, eq. 1.3.1) and target poses."""

from __future__ import annotations

import math

import msgspec

from lejon_bus.errors import InvalidInput
from lejon_bus.kinematics import Constants
from lejon_bus.ranges import check_figure
from schemas.common import Pose, WheelPair
from schemas.figures import Curve, Figure, Rotate, Translate
from schemas.profile import DriveParameters
from schemas.steer import LegReference, SteeringParameters

ORIGIN = Pose()

Primitive = Translate | Rotate | Curve
"""The figures the steerer drives; a goto is planned from them (`lejon_bus.navigation`)."""


def _ticks(value: float) -> int:
    """Target ticks are whole ticks: round half up, never negative."""
    return max(0, math.floor(abs(value) + 0.5))


def velocity(profile: DriveParameters, power: int) -> float:
    """v(P): ticks per time base at power level P, from the profile's velocity vector."""
    return profile.velocity_vector[power - profile.power_min]


def nearest_power(profile: DriveParameters, v: float) -> int:
    """P = argmin_P |v(P) − v| (report 1.3.3); the lowest such level on a tie."""
    levels = range(profile.power_min, profile.power_max + 1)
    return min(levels, key=lambda p: abs(velocity(profile, p) - v))


def wheel_speed_ratio(radius_cm: float, axle_cm: float) -> float:
    """v_inner / v_outer = (1 − α)/(1 + α), α = l/(2R) (eq. 1.3.1)."""
    alpha = axle_cm / (2.0 * radius_cm)
    return (1.0 - alpha) / (1.0 + alpha)


def figure_power(figure: Figure, profile: DriveParameters, field: str = "power") -> int:
    """P_max of the figure: its own power, or the profile's highest level."""
    if figure.power is None:
        return profile.power_max
    if not profile.power_min <= figure.power <= profile.power_max:
        raise InvalidInput(
            field,
            f"must be a power level from {profile.power_min} to {profile.power_max}, got {figure.power}",
        )
    return figure.power


def check(figure: Figure, profile: DriveParameters, field: str = "figure") -> None:
    """The rules that depend on the robot (power levels, ranges); the rest are checked when the
    figure is built. `plan` of a checked figure cannot fail."""
    figure_power(figure, profile, f"{field}.power")
    if isinstance(figure, Curve) and figure.radius_cm < profile.axle_cm / 2.0:
        raise InvalidInput(
            f"{field}.radius_cm",
            f"must be at least l/2 = {profile.axle_cm / 2.0:g} cm (half the axle), got {figure.radius_cm:g}",
        )
    check_figure(figure, profile, field)  # the tick counters' and the turns' ranges


def reference(figure: Primitive, start: Pose = ORIGIN) -> LegReference:
    """The figure's ideal path for the `lejon` controller, the robot at `start` in its frame."""
    if isinstance(figure, Translate):
        return LegReference("translate", figure.distance_cm, start=start)
    if isinstance(figure, Rotate):
        return LegReference("rotate", figure.angle_deg, start=start)
    return LegReference("curve", figure.radius_cm, figure.angle_deg, start)


def plan(figure: Primitive, profile: DriveParameters, field: str = "figure") -> SteeringParameters:
    """The steering parameters of one figure (the report's tables 1.2, set in state SETUP), with its ideal
    path from where it starts (`reference`)."""
    return msgspec.structs.replace(_plan(figure, profile, field), reference=reference(figure))


def _plan(figure: Primitive, profile: DriveParameters, field: str) -> SteeringParameters:
    check(figure, profile, field)
    k = Constants.of(profile)
    p_max = figure_power(figure, profile)
    # per-wheel TPC (UMBmark): each wheel's ticks for its own travel; 1.0 scales by default
    sl, sr = 1.0 / k.left_scale, 1.0 / k.right_scale
    if isinstance(figure, Translate):  # table 1.3
        g = figure.distance_cm * k.tpc
        d = 1 if figure.distance_cm > 0 else -1
        # drift setpoint: the right wheel's progress ahead of the left's per time base (0 nominally)
        setpoint = velocity(profile, p_max) * (sr - sl) / ((sr + sl) / 2.0) if sr != sl else 0.0
        return SteeringParameters(
            WheelPair(_ticks(g * sl), _ticks(g * sr)), WheelPair(d, d), WheelPair(p_max, p_max), setpoint
        )
    if isinstance(figure, Rotate):  # table 1.4
        g = figure.angle_deg * k.tpd
        d_left = -1 if figure.angle_deg > 0 else 1
        return SteeringParameters(
            WheelPair(_ticks(g * sl), _ticks(g * sr)),
            WheelPair(d_left, -d_left),
            WheelPair(p_max, p_max),
            0.0,
        )
    # CURVE, table 1.5: the outer wheel at P_max, the inner at the nearest level of eq. 1.3.1
    r, l = figure.radius_cm, k.axle_cm
    arc = math.pi * abs(figure.angle_deg) / 180.0 * k.tpc
    s_inner, s_outer = (sl, sr) if figure.angle_deg > 0 else (sr, sl)
    g_inner, g_outer = _ticks((r - l / 2.0) * arc * s_inner), _ticks((r + l / 2.0) * arc * s_outer)
    v_outer = velocity(profile, p_max)
    v_inner = v_outer * wheel_speed_ratio(r, l)
    p_inner = nearest_power(profile, v_inner)
    if figure.angle_deg > 0:  # left curve: the right wheel is outer, v_d = v_r − v_l > 0
        return SteeringParameters(
            WheelPair(g_inner, g_outer),
            WheelPair(1, 1),
            WheelPair(p_inner, p_max),
            v_outer - v_inner,
        )
    return SteeringParameters(
        WheelPair(g_outer, g_inner), WheelPair(1, 1), WheelPair(p_max, p_inner), v_inner - v_outer
    )


def target_pose(figure: Primitive) -> Pose:
    """The pose the figure should end at, relative to its start (tables 1.3–1.5).

    For a right curve the 2006 report's (R sin θ, R(1 − cos θ), θ) is mirrored: (R sin|θ|, −R(1 − cos θ), θ).
    """
    if isinstance(figure, Translate):
        return Pose(figure.distance_cm, 0.0, 0.0)
    if isinstance(figure, Rotate):
        return Pose(0.0, 0.0, figure.angle_deg)
    theta = math.radians(figure.angle_deg)
    side = math.copysign(1.0, theta)
    return Pose(
        figure.radius_cm * math.sin(abs(theta)),
        side * figure.radius_cm * (1.0 - math.cos(theta)),
        figure.angle_deg,
    )


def compose(base: Pose, local: Pose) -> Pose:
    """The pose `local`, given relative to `base`, in base's frame: base ⊕ local."""
    t = math.radians(base.theta_deg)
    c, s = math.cos(t), math.sin(t)
    return Pose(
        base.x_cm + c * local.x_cm - s * local.y_cm,
        base.y_cm + s * local.x_cm + c * local.y_cm,
        base.theta_deg + local.theta_deg,
    )


def relative(base: Pose, pose: Pose) -> Pose:
    """`pose` seen from `base`: the inverse of `compose`, so compose(base, relative(base, p)) == p."""
    t = math.radians(base.theta_deg)
    c, s = math.cos(t), math.sin(t)
    dx, dy = pose.x_cm - base.x_cm, pose.y_cm - base.y_cm
    return Pose(c * dx + s * dy, -s * dx + c * dy, pose.theta_deg - base.theta_deg)


def wrap_deg(angle: float) -> float:
    """An angle in degrees brought into (−180, 180]: a half turn is a left one (+180)."""
    wrapped = (angle + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def path_errors(figure: Primitive, local: Pose) -> tuple[float, float]:
    """(lateral error in cm, directional error in degrees) of a local pose against the figure.

    TRANSLATE: the offset y and the heading θ. ROTATE: how far the axle midpoint has moved, and
    the heading beyond the commanded angle (overshoot, 0 while it turns). CURVE: the distance
    from the ideal arc (positive outside it) and θ minus the arc's heading at that point.
    """
    if isinstance(figure, Translate):
        return local.y_cm, local.theta_deg
    if isinstance(figure, Rotate):
        target = figure.angle_deg
        beyond = local.theta_deg - target if target > 0 else target - local.theta_deg
        overshoot = max(0.0, beyond) * math.copysign(1.0, target)
        return math.hypot(local.x_cm, local.y_cm), overshoot
    side = math.copysign(1.0, figure.angle_deg)
    r = figure.radius_cm
    dy = local.y_cm - side * r  # from the ICC, which sits at (0, ±R)
    distance = math.hypot(local.x_cm, dy)
    along = math.atan2(local.x_cm, -side * dy)  # arc angle swept so far
    ideal = side * math.degrees(along)
    return distance - r, wrap_deg(local.theta_deg - ideal)
