"""Calibration against the 2006 report's tables: docs/tools/calibrate.md shows what `lejon calibrate` says."""

from __future__ import annotations

from pathlib import Path

import pytest

from lejon_bus.figures import plan
from lejon_bus.profile import load_profile
from schemas.figures import Rotate
from services.calibration.calibrate import ANGLES, DISTANCES, POWERS, calibrate, seed_table
from services.cli.main import main
from services.rcx_sim.core import RcxSimCore
from services.steerer.core import SteererCore

PAGE = Path(__file__).resolve().parents[2] / "docs" / "tools" / "calibrate.md"


def test_seed_tables_are_complete() -> None:
    t41 = {(r.power, r.size): (r.m[0], r.b[0]) for r in seed_table("table_4_1")}
    t43 = {(r.power, r.size): (r.m[2], r.b[2]) for r in seed_table("table_4_3")}
    assert set(t41) == {(p, d) for p in POWERS for d in DISTANCES}
    assert set(t43) == {(p, a) for p in POWERS for a in ANGLES}
    # spot checks against the printed tables
    assert t41[2, 50] == (58.6, 57) and t41[7, 400] == (397.8, 401.4)
    assert t43[4, 90] == (143, 147.2) and t43[0, 360] == (386.4, 395.6)


def test_calibration_compares_every_cell_with_means_over_the_seeds() -> None:
    cal = calibrate(load_profile("didi"), seeds=2)
    assert len(cal.translate) == 32 and len(cal.rotate) == 32
    cell = next(c for c in cal.translate if c.power == 3 and c.target == 200)
    assert (cell.seed_m, cell.seed_b) == (204.4, 204.8)
    worst = max(max(abs(c.sim_m - c.seed_m), abs(c.sim_b - c.seed_b)) for c in cal.translate)  # type: ignore[operator]
    assert cal.translate_deviation() == pytest.approx(worst)
    within = [c for c in cal.translate if max(abs(c.sim_m - c.seed_m), abs(c.sim_b - c.seed_b)) <= 3.0]  # type: ignore[operator]
    assert cal.translate_within() == len(within)
    seed_m, _, _, _ = cal.rotate_overshoot()[90.0]
    assert seed_m == pytest.approx((133.4 + 135.6 + 120 + 132.4 + 143 + 114 + 110 + 115.4) / 8 - 90)


def test_first_seed_shifts_the_robots_of_every_cell() -> None:
    # a held-out check: seeds 1..2 (first_seed = 1) and seed 0 make up the mean over seeds 0..2
    didi = load_profile("didi")
    zero, rest, all3 = calibrate(didi, 1), calibrate(didi, 2, first_seed=1), calibrate(didi, 3)
    for a, b, c in zip(zero.translate, rest.translate, all3.translate, strict=True):
        assert c.sim_m == pytest.approx((a.sim_m + 2 * b.sim_m) / 3)
    for a2, b2, c2 in zip(zero.curve, rest.curve, all3.curve, strict=True):
        assert c2.sim_b[2] == pytest.approx((a2.sim_b[2] + 2 * b2.sim_b[2]) / 3)
    assert [c.sim_m for c in rest.translate] != [c.sim_m for c in calibrate(didi, 2).translate]


def test_the_documented_tables_are_what_the_command_prints(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate"]) == 0
    printed = capsys.readouterr().out
    assert "means over 30 seeds" in printed
    assert printed in PAGE.read_text(encoding="utf-8")


def test_calibrated_didi_coasts_about_3_ticks_after_a_rotation() -> None:
    # Seed 4.2.2: "Nachrollen von 3 ticks" after the motors stop in a ROTATE. The brick brakes each
    # wheel on its target tick, so what the wheel counts past the target is its coasting.
    profile = load_profile("didi")
    sim, steerer = RcxSimCore(profile, 0, noise=False), SteererCore(profile, "lejon2006")
    params = plan(Rotate(360, power=7), profile)
    steerer.setup("c", 0, params)
    steerer.move()
    s = sim.sample()
    for _ in range(200):
        step = steerer.on_sample(s)
        s = sim.step(step.command)
        if step.finished:
            break
    assert step.finished is not None
    assert 2 <= step.finished.ticks.right - params.target_ticks.right <= 4
    assert 2 <= -step.finished.ticks.left - params.target_ticks.left <= 4
