"""Robot profiles: the shipped ones carry the 2006 report's values; bad values name field and rule."""

from pathlib import Path

import pytest

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile, parse_profile, shipped_profiles

DIDI_TOML = (Path(__file__).parents[2] / "lejon_bus" / "profiles" / "didi.toml").read_text()


def test_shipped_profiles() -> None:
    assert shipped_profiles() == ["didi", "didi2006", "hilde", "nxt", "spike"]


def test_didi_has_the_appendix_a_values() -> None:
    p = load_profile("didi")
    assert (p.ticks_nominal, p.axle_cm, p.wheel_diameter_cm, p.gear_teeth) == (16, 10.5, 7.0, (40, 24))
    assert p.sensors_count_backward and not p.motors_reversed
    assert (p.pid.kp, p.pid.ki, p.pid.kd) == (1.56, 0.48, 0.8)
    assert (p.time_base_ms, p.max_ticks_per_time_base) == (100, 6)
    assert p.velocity_vector == [1, 3, 5, 5, 6, 6, 6, 6]
    assert (p.power_min, p.power_max) == (0, 7)
    assert (p.ppt1.t1, p.ppt1.tv, p.ppt1.ks, p.ppt1.ks_time_base_ms) == (1.7371, 0.2786, 15.3, 200)


def test_hilde_is_a_dual_differential_drive_and_nxt_has_100_levels() -> None:
    assert load_profile("hilde").drive == "ddd"
    nxt = load_profile("nxt")
    assert (nxt.ticks_nominal, nxt.gear_teeth, nxt.power_max, len(nxt.velocity_vector)) == (
        360,
        (1, 1),
        100,
        101,
    )


def test_spike_is_a_build_hat_driving_base_on_ports_a_and_b() -> None:
    p = load_profile("spike")
    assert (p.ticks_nominal, p.wheel_diameter_cm, p.axle_cm, p.gear_teeth) == (360, 5.6, 11.2, (1, 1))
    assert (p.ports.motor_left, p.ports.motor_right, p.ports.sensor_left, p.ports.sensor_right) == (
        "A",
        "B",
        "A",
        "B",
    )
    assert (p.power_max, len(p.velocity_vector), p.counter_max) == (100, 101, 2**31 - 1)
    assert max(p.velocity_vector) <= p.max_ticks_per_time_base


def test_a_user_profile_loads_from_a_path(tmp_path: Path) -> None:
    path = tmp_path / "mine.toml"
    path.write_text(
        DIDI_TOML.replace('name = "didi"', 'name = "mine"').replace("axle_cm = 10.5", "axle_cm = 12")
    )
    p = load_profile(str(path))
    assert (p.name, p.axle_cm) == ("mine", 12.0)


@pytest.mark.parametrize(
    ("old", "new", "field", "rule"),
    [
        ("axle_cm = 10.5", "axle_cm = -1", "axle_cm", "> 0"),
        ("ticks_nominal = 16", 'ticks_nominal = "16"', "ticks_nominal", "Expected `int`"),
        ("gear_teeth = [40, 24]", "gear_teeth = [40, 0]", "gear_teeth[1]", "Expected `int` >= 1"),
        ('drive = "dd"', 'drive = "tank"', "drive", "Invalid enum value 'tank'"),
        ("velocity_vector = [1, 3, 5, 5, 6, 6, 6, 6]", "velocity_vector = [1, 3, 5]", "velocity_vector",
         "one entry per power level (8 for 0..7), got 3"),
        ("velocity_vector = [1, 3, 5, 5, 6, 6, 6, 6]", "velocity_vector = [1, 3, 5, 4, 6, 6, 6, 6]",
         "velocity_vector", "must not decrease"),
        ("power_min = 0", "power_min = 7", "power_max", "greater than power_min"),
        ("kp = 1.56", "kp = 1.56\nki2 = 3", "pid", "unknown field `ki2`"),
        ("t1 = 1.7371", "t1 = 0", "ppt1.t1", "> 0"),
    ],
)  # fmt: skip
def test_bad_profiles_name_the_field_and_the_rule(old: str, new: str, field: str, rule: str) -> None:
    assert old in DIDI_TOML
    with pytest.raises(InvalidInput) as caught:
        parse_profile(DIDI_TOML.replace(old, new, 1))
    assert caught.value.field == field
    assert rule in caught.value.rule


def test_missing_field_and_broken_toml() -> None:
    with pytest.raises(InvalidInput) as caught:
        parse_profile(DIDI_TOML.replace("axle_cm = 10.5\n", ""))
    assert "missing required field `axle_cm`" in str(caught.value)
    with pytest.raises(InvalidInput, match="is not valid TOML"):
        parse_profile("name = ")


def test_unknown_profile_name() -> None:
    with pytest.raises(InvalidInput, match="no shipped profile or file named 'robbie'"):
        load_profile("robbie")
