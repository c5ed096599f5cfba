"""The calibration against the seed's tables: docs/calibration.md shows what `lejon calibrate` prints."""

from __future__ import annotations

from pathlib import Path

import pytest

from lejon_bus.figures import plan
from lejon_bus.profile import load_profile
from schemas.figures import Rotate
from services.calibration import ANGLES, DISTANCES, POWERS, TABLE_4_1, TABLE_4_3, calibrate
from services.cli.main import main
from services.rcx_sim.core import RcxSimCore
from services.steerer.core import SteererCore

PAGE = Path(__file__).resolve().parents[1] / "docs" / "calibration.md"


def test_seed_tables_are_complete() -> None:
    assert set(TABLE_4_1) == set(POWERS) and set(TABLE_4_3) == set(POWERS)
    assert all(len(row) == len(DISTANCES) for row in TABLE_4_1.values())
    assert all(len(row) == len(ANGLES) for row in TABLE_4_3.values())
    # spot checks against the printed tables
    assert TABLE_4_1[2][0] == (58.6, 57) and TABLE_4_1[7][3] == (397.8, 401.4)
    assert TABLE_4_3[4][1] == (143, 147.2) and TABLE_4_3[0][3] == (386.4, 395.6)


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
    assert seed_m == pytest.approx(sum(TABLE_4_3[p][1][0] for p in POWERS) / 8 - 90)


def test_the_documented_tables_are_what_the_command_prints(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["calibrate"]) == 0
    printed = capsys.readouterr().out
    assert "means over 30 seeds" in printed
    assert printed in PAGE.read_text(encoding="utf-8")


def test_calibrated_didi_coasts_about_3_ticks_after_a_rotation() -> None:
    # Seed 4.2.2: "Nachrollen von 3 ticks" after the motors stop in a ROTATE. The brick brakes each
    # wheel on its target tick, so what the wheel counts past the target is its coasting.
    profile = load_profile("didi")
    sim, steerer = RcxSimCore(profile, 0, noise=False), SteererCore(profile)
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
