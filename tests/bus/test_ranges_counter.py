"""Ranges never plan beyond the counter: a figure is accepted exactly when it plans within it.

For every figure type and every shipped profile (and DIDI after a UMBmark, with per-wheel scales
≠ 1 and its effective axle), each wheel's ticks are computed here once more by hand from tables
1.3–1.5 (TRANSLATE d · TPC, ROTATE θ · TPD, CURVE (R ∓ l/2) · θ · TPC, each wheel's TPC = TPC / its
scale). The figures are drawn by their ticks, so both sides of every edge are tried: whatever
`plan` accepts targets 0 to `counter_max` ticks on every wheel (and one tick at least on the one
that drives furthest), exactly the rounded hand-computed ticks; whatever plans within the counter
(with the turns and the radius within their ranges) is accepted.
"""

from __future__ import annotations

import math

import msgspec
import pytest
from hypothesis import example, given
from hypothesis import strategies as st

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import Primitive, plan
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from lejon_bus.ranges import MAX_TURNS, MIN_TICKS, Ranges
from schemas.figures import Curve, Rotate, Translate
from schemas.profile import DriveParameters

EDGE = 1e-9
"""Relative band around an edge where float rounding may fall either way: not judged."""


def umbmarked(profile: DriveParameters) -> DriveParameters:
    d = profile.wheel_diameter_cm
    return msgspec.structs.replace(
        profile,
        wheel_diameter_left_cm=d * 0.993,
        wheel_diameter_right_cm=d * 1.004,
        axle_effective_cm=profile.axle_cm * 1.02,
    )


PROFILES = {name: load_profile(name) for name in ("didi", "didi2006", "hilde", "nxt")}
PROFILES["didi-umbmarked"] = umbmarked(PROFILES["didi"])
PROFILES["didi-umbmarked-right"] = msgspec.structs.replace(  # the right wheel the smaller one
    PROFILES["didi"], wheel_diameter_left_cm=PROFILES["didi"].wheel_diameter_cm * 1.004,
    wheel_diameter_right_cm=PROFILES["didi"].wheel_diameter_cm * 0.99,
)  # fmt: skip
PROFILES["didi-200"] = msgspec.structs.replace(PROFILES["didi"], counter_max=200)
"""A counter that binds before the turns do: ROTATE's range is its own (200 ticks: 1800°)."""


def hand_ticks(figure: Primitive, profile: DriveParameters) -> tuple[float, float]:
    """(left, right) ticks by tables 1.3–1.5, magnitudes before rounding."""
    k = Constants.of(profile)
    tpc_l, tpc_r = k.tpc / k.left_scale, k.tpc / k.right_scale
    if isinstance(figure, Translate):
        return abs(figure.distance_cm) * tpc_l, abs(figure.distance_cm) * tpc_r
    if isinstance(figure, Rotate):  # each wheel on a circle of diameter l: θ/360 · π l · TPC
        arc = abs(figure.angle_deg) / 360.0 * math.pi * k.axle_cm
        return arc * tpc_l, arc * tpc_r
    theta = math.radians(abs(figure.angle_deg))
    inner = abs(figure.radius_cm - k.axle_cm / 2.0) * theta
    outer = (figure.radius_cm + k.axle_cm / 2.0) * theta
    left, right = (inner, outer) if figure.angle_deg > 0 else (outer, inner)
    return left * tpc_l, right * tpc_r


def round_half_up(ticks: float) -> int:
    return math.floor(ticks + 0.5)


def near(value: float, edge: float) -> bool:
    return abs(value - edge) <= EDGE * max(abs(edge), 1.0)


@st.composite
def figures_by_ticks(draw: st.DrawFn) -> tuple[str, Primitive]:
    """A profile and a figure whose furthest wheel drives about `ticks` ticks: 0 to twice the
    counter, the edges (0.5, 1, counter_max) and their neighbours (±3 %) drawn often."""
    name = draw(st.sampled_from(sorted(PROFILES)))
    profile = PROFILES[name]
    k = Constants.of(profile)
    top = float(profile.counter_max)
    edge = draw(st.sampled_from([MIN_TICKS, 1.0, top, top / 2.0]))
    ticks = draw(
        st.one_of(
            st.floats(0.0, 2.0 * top, allow_nan=False, exclude_min=True),
            st.floats(edge * 0.97, edge * 1.03, allow_nan=False, exclude_min=True),
            st.just(edge),
        )
    )
    sign = draw(st.sampled_from([1.0, -1.0]))
    kind = draw(st.sampled_from(["translate", "rotate", "curve"]))
    widest = max(1.0 / k.left_scale, 1.0 / k.right_scale)
    if kind == "translate":
        return name, Translate(sign * max(ticks / (k.tpc * widest), 1e-300))
    if kind == "rotate":
        return name, Rotate(sign * min(max(ticks / (k.tpd * widest), 1e-300), 3.0 * 360.0 * MAX_TURNS))
    largest = Ranges.of(profile).radius_cm[1]
    middle = min(400.0, largest / 2.0)
    radius = draw(
        st.one_of(
            st.just(profile.axle_cm / 2.0),
            st.floats(profile.axle_cm / 2.0, middle),
            st.floats(middle, 2.0 * largest),
        )
    )
    angle = max(math.degrees(ticks / ((radius + k.axle_cm / 2.0) * k.tpc * widest)), 1e-300)
    return name, Curve(radius, sign * min(angle, 3.0 * 360.0 * MAX_TURNS))


def other_rules_hold(figure: Primitive, profile: DriveParameters) -> bool:
    """The rules beside the counter's: at most MAX_TURNS turns, a curve's radius in its range."""
    ranges = Ranges.of(profile)
    if isinstance(figure, Rotate):
        return abs(figure.angle_deg) <= 360.0 * MAX_TURNS
    if isinstance(figure, Curve):
        low, high = ranges.radius_cm
        return abs(figure.angle_deg) <= ranges.curve_deg and low <= figure.radius_cm <= high
    return True


def judged(figure: Primitive, profile: DriveParameters) -> bool:
    """Far enough from every edge for float rounding not to decide."""
    ranges = Ranges.of(profile)
    furthest = max(hand_ticks(figure, profile))
    edges = [near(furthest, MIN_TICKS), near(furthest, float(profile.counter_max))]
    if isinstance(figure, Rotate | Curve):
        edges.append(near(abs(figure.angle_deg), 360.0 * MAX_TURNS))
    if isinstance(figure, Curve):
        edges += [near(figure.radius_cm, ranges.radius_cm[0]), near(figure.radius_cm, ranges.radius_cm[1])]
    return not any(edges)


@given(figures_by_ticks())
@example(("didi", Curve(428.0, 3600.0)))  # the outer wheel 33,010 ticks without + l/2: refused
@example(("didi", Curve(428.0, -3600.0)))
@example(("didi-umbmarked", Translate(27000.0)))  # the smaller left wheel counts more ticks per cm
@example(("didi-umbmarked", Curve(27000.0, -0.01)))  # a huge radius: the scaled inner wheel leads
def test_a_figure_is_accepted_exactly_when_it_plans_within_the_counter(case: tuple[str, Primitive]) -> None:
    name, figure = case
    profile = PROFILES[name]
    left, right = hand_ticks(figure, profile)
    fits = MIN_TICKS <= max(left, right) <= profile.counter_max and other_rules_hold(figure, profile)
    try:
        params = plan(figure, profile)
    except InvalidInput as error:
        assert error.field.startswith("figure.") and error.rule
        if judged(figure, profile):
            assert not fits, f"{figure} plans {left:.6g}, {right:.6g} ticks but was refused: {error}"
        return
    ticks = (params.target_ticks.left, params.target_ticks.right)
    assert all(0 <= t <= profile.counter_max for t in ticks), (figure, ticks)
    assert max(ticks) >= 1
    for t, hand in zip(ticks, (left, right), strict=True):  # what was checked is what is planned
        assert round_half_up(hand * (1.0 - EDGE)) <= t <= round_half_up(hand * (1.0 + EDGE)), (figure, ticks)
    if judged(figure, profile):
        assert fits, f"{figure} was accepted but plans {left:.6g}, {right:.6g} ticks"


@pytest.mark.parametrize("name", sorted(PROFILES))
def test_the_ranges_edges_are_the_counters(name: str) -> None:
    """At each range's upper edge the wheel with the most ticks per cm plans counter_max ticks."""
    profile = PROFILES[name]
    r = Ranges.of(profile)
    top = profile.counter_max
    for figure, furthest in [
        (Translate(r.distance_cm[1]), top),
        (Translate(-r.distance_cm[0]), 1),
        (Rotate(r.rotate_deg[0]), 1),
    ]:
        ticks = plan(figure, profile).target_ticks
        assert max(ticks.left, ticks.right) == furthest, figure
    with pytest.raises(InvalidInput, match="1 to"):
        plan(Translate(r.distance_cm[1] * (1.0 + 1e-6) + 2.0 / Constants.of(profile).tpc), profile)


def test_every_range_is_told_by_its_field() -> None:
    """What `lejon profile` shows (DIDI: 16-bit counter, 1.2126 ticks per cm)."""
    assert Ranges.of(PROFILES["didi"]).rules() == {
        "translate.distance_cm": "0.4123 to 27021.9 cm either way",
        "rotate.angle_deg": "4.5 to 3600 degrees either way",
        "curve.radius_cm": "5.25 to 27021.9 cm",
        "curve.angle_deg": "up to 3600 degrees either way, the outer wheel 1 to 32767 ticks",
    }
    umbmarked = Ranges.of(PROFILES["didi-umbmarked"])  # the left wheel, 0.7 % smaller, counts more
    assert umbmarked.distance_cm[1] == pytest.approx(27021.9 * 0.993, abs=0.1)
    assert umbmarked.distance_cm[0] == pytest.approx(0.5 / (Constants.of(PROFILES["didi"]).tpc / 0.993))
