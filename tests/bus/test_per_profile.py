"""What a profile derives, once per profile object: `per_profile`, and the `derived` block of
`lejon profile --json` (DIDI by hand: TPC = 16 · 5/3 / (7π), eq. 1.2.6; DTPD, TPD eq. 1.2.7–1.2.8)."""

from __future__ import annotations

import math

import msgspec
import pytest

from lejon_bus import kinematics
from lejon_bus.kinematics import Constants, clear_per_profile, per_profile
from lejon_bus.profile import load_profile
from schemas.profile import DriveParameters

DIDI = load_profile("didi")


def test_a_derived_value_is_computed_once_per_profile_object() -> None:
    calls: list[DriveParameters] = []

    def compute(profile: DriveParameters) -> float:
        calls.append(profile)
        return profile.axle_cm * 2.0

    derived = per_profile(compute)
    other = msgspec.structs.replace(DIDI, axle_cm=12.0)
    assert derived(DIDI) == 21.0 and derived(DIDI) == 21.0
    assert derived(other) == 24.0 and derived(DIDI) == 21.0
    assert calls == [DIDI, other]  # each object once
    equal = msgspec.structs.replace(DIDI)  # an equal profile is another object: computed for itself
    assert derived(equal) == 21.0 and calls[-1] is equal
    clear_per_profile()
    assert derived(DIDI) == 21.0 and len(calls) == 4  # forgotten, computed again


def test_at_most_per_profile_max_profiles_are_kept(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(kinematics, "PER_PROFILE_MAX", 2)
    calls: list[float] = []
    derived = per_profile(lambda p: calls.append(p.axle_cm) or p.axle_cm)
    profiles = [msgspec.structs.replace(DIDI, axle_cm=float(a)) for a in (10, 11, 12)]
    for p in profiles[:2]:
        derived(p)
    derived(profiles[0])  # kept: the two fit
    assert calls == [10.0, 11.0]
    derived(profiles[2])  # a third: the cache is emptied first
    derived(profiles[0])
    assert calls == [10.0, 11.0, 12.0, 10.0]


def test_the_derived_block_names_each_constant() -> None:
    k = Constants.of(DIDI)
    tpc = 16 * 5 / 3 / (7 * math.pi)
    assert k.derived() == pytest.approx(
        {
            "ticks_effective": 16 * 5 / 3,
            "tpc": tpc,
            "dtpd": math.pi * 10.5 / 180 * tpc,
            "tpd": math.pi * 10.5 / 360 * tpc,
            "q_s_cm": 1 / tpc,
            "q_theta_curve_deg": 180 / (math.pi * 10.5 * tpc),
            "q_theta_rotate_deg": 360 / (math.pi * 10.5 * tpc),
        }
    )
