"""The figure ranges of lejon_bus.ranges: derived from the profile, refused with the field and the rule,
and, for any float at all, `plan` either refuses or plans whole ticks the counter can hold."""

import json
import math

import msgspec
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import plan
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from lejon_bus.ranges import MAX_TURNS, MIN_TICKS, Ranges, wheel_ticks
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.profile import DriveParameters
from services.cli.main import main

DIDI = load_profile("didi")
PROFILES = [load_profile(name) for name in ("didi", "hilde", "nxt")]


def test_didis_ranges_come_from_its_constants_and_its_16_bit_counter() -> None:
    r, k = Ranges.of(DIDI), Constants.of(DIDI)
    assert DIDI.counter_max == 32767
    assert r.distance_cm == pytest.approx((0.5 / k.tpc, 32767 / k.tpc))
    assert r.distance_cm[1] == pytest.approx(27021.9, abs=0.1)  # 270 m of 16-bit ticks
    assert r.rotate_deg == pytest.approx((4.5, 360.0 * MAX_TURNS))  # half of 9 degrees per tick
    assert r.radius_cm == pytest.approx((5.25, 32767 / k.tpc))
    assert load_profile("nxt").counter_max == 2**31 - 1


@pytest.mark.parametrize(
    ("figure", "field", "rule"),
    [
        (Curve(1e308, 90.0), "figure.radius_cm", "must be from 5.25 to 27021.9 cm"),
        (Translate(1e308), "figure.distance_cm", "must be from 0.4123 to 27021.9 cm in magnitude"),
        (Translate(1e20), "figure.distance_cm", "got 1e+20"),
        (Translate(-1e15), "figure.distance_cm", "got 1e+15"),
        (Translate(1e-300), "figure.distance_cm", "got 1e-300"),
        (Translate(0.4), "figure.distance_cm", "1 to 32767 ticks"),
        (Rotate(1e308), "figure.angle_deg", "must be from 4.5 to 3600 degrees"),
        (Rotate(-4.0), "figure.angle_deg", "got 4"),
        (Curve(50.0, 1e308), "figure.angle_deg", "must be from 0 to 3600 degrees"),
        (Curve(20000.0, 3000.0), "figure.angle_deg", "the outer wheel must drive 1 to 32767 ticks"),
        (Curve(5.25, 0.001), "figure.angle_deg", "the outer wheel must drive 1 to 32767 ticks"),
    ],
)
def test_a_figure_outside_its_range_is_refused_by_field(figure: Figure, field: str, rule: str) -> None:
    with pytest.raises(InvalidInput) as caught:
        plan(figure, DIDI)
    assert caught.value.field == field
    assert rule in caught.value.rule


def test_the_edges_of_the_ranges_plan() -> None:
    r = Ranges.of(DIDI)
    assert plan(Translate(r.distance_cm[1]), DIDI).target_ticks.left == 32767
    assert plan(Translate(-r.distance_cm[0]), DIDI).target_ticks.left == 1
    assert plan(Rotate(4.5), DIDI).target_ticks.right == 1
    assert plan(Rotate(-3600.0), DIDI).target_ticks.left == 400
    ten_turns = plan(Curve(5.25, 3600.0), DIDI).target_ticks  # the inner wheel stands
    assert (ten_turns.left, ten_turns.right) == (0, round(10.5 * 20 * math.pi * Constants.of(DIDI).tpc))


@pytest.mark.parametrize(
    ("argv", "field"),
    [
        (["plan", "curve", "1e308", "90"], "figure.radius_cm"),
        (["plan", "translate", "1e-300"], "figure.distance_cm"),
        (["simulate", "curve", "1e308", "90"], "figures[0].radius_cm"),
        (["simulate", "translate", "1e15"], "figures[0].distance_cm"),
        (["plan", "rotate", "inf"], "angle_deg"),
    ],
)
def test_the_cli_refuses_out_of_range_figures_with_exit_2(
    argv: list[str], field: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"lejon: invalid {field}: ")


floats = st.floats(allow_nan=True, allow_infinity=True)
powers = st.none() | st.integers(-3, 200)
any_figure = st.one_of(
    st.builds(lambda d, p: {"type": "translate", "distance_cm": d, "power": p}, floats, powers),
    st.builds(lambda a, p: {"type": "rotate", "angle_deg": a, "power": p}, floats, powers),
    st.builds(
        lambda r, a, p: {"type": "curve", "radius_cm": r, "angle_deg": a, "power": p}, floats, floats, powers
    ),
)


def within_every_range(figure: Figure, profile: DriveParameters) -> bool:
    """The power level, the turns, the radius and each wheel's ticks within their ranges."""
    if figure.power is not None and not profile.power_min <= figure.power <= profile.power_max:
        return False
    if isinstance(figure, Goto):
        return True
    ranges = Ranges.of(profile)
    if isinstance(figure, Rotate | Curve) and abs(figure.angle_deg) > 360.0 * MAX_TURNS:
        return False
    if isinstance(figure, Curve) and not ranges.radius_cm[0] <= figure.radius_cm <= ranges.radius_cm[1]:
        return False
    return MIN_TICKS <= max(wheel_ticks(figure, profile)) <= profile.counter_max


@settings(max_examples=600, deadline=None)
@given(any_figure, st.sampled_from(PROFILES))
def test_plan_of_any_floats_refuses_or_plans_ticks_the_counter_holds(
    raw: dict[str, object], profile: object
) -> None:
    assert isinstance(profile, DriveParameters)
    try:
        figure: Figure = msgspec.convert(raw, Figure)  # type: ignore[arg-type]
    except msgspec.ValidationError:
        return  # NaN, infinity, zero, a negative power: refused when the figure is built
    try:
        params = plan(figure, profile)
    except InvalidInput as error:
        assert error.field.startswith("figure.") and error.rule
        assert not within_every_range(figure, profile), (figure, error)  # refused for a reason
        return
    assert within_every_range(figure, profile)
    ticks = (params.target_ticks.left, params.target_ticks.right)
    assert all(0 <= t <= profile.counter_max for t in ticks)
    assert max(ticks) >= 1
    assert math.isfinite(params.drift_setpoint)


def test_lejon_profile_shows_the_ranges(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["profile", "didi", "--json"]) == 0
    ranges = json.loads(capsys.readouterr().out)["ranges"]
    assert ranges["translate.distance_cm"] == "0.4123 to 27021.9 cm either way"
    assert ranges["rotate.angle_deg"] == "4.5 to 3600 degrees either way"
