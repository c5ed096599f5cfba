"""`lejon fit`: the measurement tables, the profile patch, and a fit that recovers known parameters."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile, parse_profile, profile_text
from schemas.figures import Curve, Rotate, Translate
from services.calibration.calibrate import calibrate
from services.calibration.fit import (
    Residual,
    Search,
    Simulated,
    figure_groups,
    fit,
    p_within,
    parse_parameters,
    residuals,
    runs_for_noise,
    score,
    simulate_table,
    with_parameters,
)
from services.calibration.measurement_csv import COLUMNS, Measurement, parse_table, read_table, read_tables
from services.calibration.profile_patch import patch_profile
from services.cli.main import main

HEADER = ",".join(COLUMNS)


def test_the_shipped_seed_tables_hold_every_cell() -> None:
    t41, t42, t43, t44, t45 = (read_table(f"table_4_{n}") for n in range(1, 6))
    assert (len(t41), len(t42), len(t43), len(t44), len(t45)) == (32, 16, 32, 32, 16)
    # spot checks against the printed tables (report 4.2) and table 4.5's published columns
    cell = next(r for r in t41 if r.power == 2 and r.size == 50)
    assert (cell.m, cell.b, cell.controller, cell.stop, cell.runs) == (
        (58.6, None, None),
        (57, None, None),
        "lejon2006",
        "sample",
        5,
    )
    assert next(r for r in t43 if r.power == 4 and r.size == 90).m[2] == 143
    nav = next(r for r in t42 if r.power == 4 and r.size == 200)
    assert (nav.m, nav.b, nav.controller, nav.stop) == (
        (173.67, -14, -3.33),
        (200.67, 0, 0),
        "rotation-navigator",
        "tick",
    )
    assert next(r for r in t44 if r.power == 0 and r.size == 90).m == (None, None, None)  # n.e.
    curve = next(r for r in t45 if r.power == 5 and r.size == 180)
    assert curve.figure == Curve(50, 180, power=5) and curve.b == (20.8, 118.6, 150)
    assert len(read_tables(["seed"])) == 112


@pytest.mark.parametrize(
    ("row", "field", "rule"),
    [
        ("spin,50,3,lejon2006,sample,1,,,,,,5", "t:2.figure", "must be translate, rotate or curve"),
        ("curve,50,3,lejon2006,sample,1,,,,,,5", "t:2.size", "a curve takes RADIUS ANGLE"),
        ("translate,0,3,lejon2006,sample,1,,,,,,5", "t:2.size", "must not be zero"),
        ("translate,50,-1,lejon2006,sample,1,,,,,,5", "t:2.power", "non-negative integer"),
        ("translate,50,3,pid,sample,1,,,,,,5", "t:2.controller", "must be one of"),
        ("curve,50 45,3,rotation-navigator,tick,1,,,,,,5", "t:2.controller", "translate and rotate only"),
        ("translate,50,3,lejon2006,soon,1,,,,,,5", "t:2.stop", "must be one of tick, sample"),
        ("translate,50,3,lejon2006,sample,abc,,,,,,5", "t:2.m_x_cm", "must be a number or empty"),
        ("translate,50,3,lejon2006,sample,nan,,,,,,5", "t:2.m_x_cm", "must be finite"),
        ("translate,50,3,lejon2006,sample,1,,,,,,0", "t:2.runs", "positive integer"),
        ("translate,50,3,lejon2006,sample,1,,,,,5", "t:2", "must have 12 columns"),
    ],
)
def test_a_bad_cell_names_its_line_and_column(row: str, field: str, rule: str) -> None:
    with pytest.raises(InvalidInput) as error:
        parse_table(f"{HEADER}\n{row}\n", "t")
    assert error.value.field == field and rule in error.value.rule


def test_comments_and_a_wrong_header() -> None:
    rows = parse_table(f"# a note\n{HEADER}\n\n# another\nrotate,90,2,ppt1,tick,,,95,,,92,4\n", "t")
    assert rows == [Measurement(Rotate(90, power=2), "ppt1", "tick", (None, None, 95), (None, None, 92), 4)]
    with pytest.raises(InvalidInput, match="the header must be"):
        parse_table("figure,size\n", "t")
    with pytest.raises(InvalidInput, match="has no rows"):
        parse_table(HEADER + "\n", "t")
    with pytest.raises(InvalidInput) as error:
        read_table("/nonexistent/table.csv")
    assert error.value.field == "measurements"


def test_patch_keeps_layout_and_comments_and_adds_missing_keys() -> None:
    text, source = profile_text("didi")
    out = patch_profile(text, "sim", {"battery": 0.95, "slip_sd": 0.04123456, "axle_sd": 0.02}, source)
    profile = parse_profile(out)
    assert (profile.sim.battery, profile.sim.slip_sd, profile.sim.axle_sd) == (0.95, 0.041235, 0.02)
    assert "battery = 0.95                # torque factor on the PPT1 speeds of table 1.6" in out
    assert len(out.splitlines()) == len(text.splitlines())  # every key was there: nothing added
    added = patch_profile(
        "\n".join(line for line in text.splitlines() if "slip_sd" not in line), "sim", {"slip_sd": 0.1}
    )
    assert parse_profile(added).sim.slip_sd == 0.1
    top = patch_profile(text, None, {"axle_cm": 10.75})
    assert parse_profile(top).axle_cm == 10.75 and parse_profile(top).sim == parse_profile(text).sim
    with pytest.raises(InvalidInput) as error:
        patch_profile(text, "sim", {"battery": 3.0})
    assert error.value.field == "sim.battery"


def test_parameters_take_default_or_given_bounds() -> None:
    assert parse_parameters(["battery", "slip_sd=0:0.1"]) == {"battery": (0.7, 1.2), "slip_sd": (0.0, 0.1)}
    for spec, rule in (
        ("ticks_nominal", "not a physical"),
        ("slip_sd", "no default bounds"),
        ("battery=2:1", "LO < HI"),
    ):
        with pytest.raises(InvalidInput, match=rule):
            parse_parameters([spec])


def test_p_within_blurs_the_tolerance_by_the_seeds_noise() -> None:
    # σ = √(se² + (0.25 t)²); t = 3 cm, se = 0: σ = 0.75, so Φ(±4), Φ(0) − Φ(−8), Φ(−2) − Φ(−10)
    assert p_within(0.0, 3.0, 0.0) == pytest.approx(0.9999367, abs=1e-7)
    assert p_within(3.0, 3.0, 0.0) == pytest.approx(0.5, abs=1e-9)  # on the edge
    assert p_within(-4.5, 3.0, 0.0) == pytest.approx(0.0227501, abs=1e-7)
    assert p_within(0.0, 3.0, 1.0) == pytest.approx(0.9836049, abs=1e-7)  # σ = 1.25: Φ(±2.4)
    assert p_within(3.0, 3.0, 1.0) == pytest.approx(0.5 - 7.9e-7, abs=1e-8)  # Φ(0) − Φ(−4.8)


def _two_cells(residual: float, second: float = 100) -> tuple[list[Measurement], list[Residual]]:
    """TRANSLATE 100 cm at P1 met exactly, and `second` cm at P2 missed by `residual`."""
    rows = [
        Measurement(Translate(d, power=p), "lejon2006", "sample", (d, None, None), (None,) * 3, 5)
        for p, d in ((1, 100), (2, second))
    ]
    return rows, [Residual(0, "M x_cm", 100, 100), Residual(1, "M x_cm", second, second + residual)]


def test_the_loss_counts_cells_or_means_over_the_power_levels_by_hand() -> None:
    rows, res = _two_cells(4.5)
    assert figure_groups(rows) == [[0, 1]]
    got = score(rows, res)
    # cells P1 (r = 0: 1 − 0.9999367) and P2 (r = 4.5: 1 − 0.0227501), 2 terms, plus
    # 0.1 · mean(0, 1.5²/(1 + 1.5²)) for z = 0, 1.5
    assert got.expected_misses == pytest.approx(0.977313, abs=1e-6)
    assert got.loss == pytest.approx(0.977313 / 2 + 0.1 * (2.25 / 3.25) / 2, abs=1e-6)
    assert (got.cells_within, got.cells, got.groups) == (1, 2, 0)
    # judged by the mean over the power levels (table 4.3): one term, r = 2.25: Φ(1) − Φ(−7)
    means = score(rows, res, means_only={0, 1})
    assert means.expected_misses == pytest.approx(1 - 0.8413447, abs=1e-6)
    assert means.loss == pytest.approx(1 - 0.8413447 + 0.1 * 0.75**2 / (1 + 0.75**2), abs=1e-6)
    assert (means.cells, means.groups_within, means.groups) == (0, 1, 1)
    # two sizes, no group: a cell far out costs hardly more than one just out (the cap), the
    # difference is the smooth term's alone, 0.1 · (60²/(1+60²) − 2²/(1+2²)) / 2 for t = 3 cm
    far, near = score(*_two_cells(180.0, 50)).loss, score(*_two_cells(6.0, 50)).loss
    assert far - near == pytest.approx(0.1 * (3600 / 3601 - 4 / 5) / 2, abs=1e-4)
    inside = [score(*_two_cells(r, 50)).loss for r in (0.5, 1.0, 2.0, 3.0)]
    assert inside == sorted(inside) and inside[0] < inside[1]  # a slope inside the tolerance


def test_a_curve_cell_is_judged_within_six_cm_and_twelve_degrees() -> None:
    # table 4.5's target, as `lejon calibrate` counts it; a line keeps ±3 cm, ±10°
    seed_m, seed_b = (41.2, 17.8, 48.4), (38.0, 20.8, 42.8)
    curve = Measurement(Curve(50, 45, power=4), "lejon2006", "sample", seed_m, seed_b, 5)
    line_m, line_b = (106.4, None, None), (105.4, None, None)
    line = Measurement(Translate(100, power=4), "lejon2006", "sample", line_m, line_b, 5)
    sims = [Simulated((46.2, 17.8, 59.4), (38, 20.8, 42.8)), Simulated((110.4, 0, 0), (105.4, 0, 0))]
    res = residuals([curve, line], sims)
    assert [(r.quantity, r.tolerance, r.within) for r in res[:3]] == [
        ("M x_cm", 6.0, True),  # 5 cm off: within 6
        ("M y_cm", 6.0, True),
        ("M theta_deg", 12.0, True),  # 11° off: within 12
    ]
    assert [(r.tolerance, r.within) for r in res[6:]] == [(3.0, False), (3.0, True)]  # 4 cm off: out
    got = score([curve, line], res)
    assert (got.cells_within, got.cells) == (1, 2)
    # by hand: a curve's σ = 0.25 t = 1.5 cm, 3°; M x r = 5: Φ(0.667) − Φ(−7.33), M θ r = 11:
    # Φ(0.333) − Φ(−7.67), the four values met exactly Φ(4) − Φ(−4) = 0.9999367 each; the line's
    # M x r = 4 at σ = 0.75: Φ(−1.333) − Φ(−9.33), its B x exact
    p_curve = 0.7475075 * 0.6305587 * 0.9999367**4
    p_line = 0.0912112 * 0.9999367
    assert got.expected_misses == pytest.approx((1 - p_curve) + (1 - p_line), abs=1e-6)


def test_runs_for_noise_asks_a_third_of_the_tolerance_of_the_seeds() -> None:
    rows, _ = _two_cells(0.0)
    rows = [*rows, rows[0]]
    # sd over the 10 runs 3, 6, 30 cm: (sd / 3 cm / (1/3))² = 9 (→ 10, the least), 36, 900 (→ 60)
    sims = [
        Simulated((100.0, 0.0, 0.0), (0.0,) * 3, (sd / 10**0.5, 0.0, 0.0), (0.0,) * 3, 10)
        for sd in (3, 6, 30)
    ]
    assert runs_for_noise(sims, rows, 10, 60) == [10, 36, 60]


def test_a_row_runs_its_own_number_of_robots() -> None:
    rows = [r for r in read_table("table_4_1") if r.power == 3 and r.size in (50, 200)]
    both = simulate_table(load_profile("didi"), rows, [2, 3])
    alone = [simulate_table(load_profile("didi"), [row], n)[0] for row, n in zip(rows, (2, 3), strict=True)]
    assert both == alone and [s.runs for s in both] == [2, 3]
    assert both[1].m_se[0] > 0


def _table_of(profile_values: dict[str, float], runs: int) -> list[Measurement]:
    """A table the simulator itself produced, with known parameters."""
    cells = [Translate(200, power=5), Rotate(180, power=5)]
    rows = [Measurement(f, "lejon2006", "sample", (None,) * 3, (None,) * 3, runs) for f in cells]
    truth = with_parameters(load_profile("didi"), profile_values)
    sims = simulate_table(truth, rows, runs)
    return [
        Measurement(r.figure, r.controller, r.stop, s.m, s.b, runs) for r, s in zip(rows, sims, strict=True)
    ]


@pytest.mark.parametrize(
    ("search", "known"),
    [
        # a refit: the known values lie within the local search's first population
        ("local", {"rolling_diameter_scale": 1.02, "axle_scale": 1.025}),
        ("global", {"rolling_diameter_scale": 1.03, "axle_scale": 1.05}),
    ],
)
def test_the_fit_recovers_known_parameters_from_a_simulated_table(
    search: Search, known: dict[str, float]
) -> None:
    rows = _table_of(known, runs=1)
    bounds = {"rolling_diameter_scale": (0.9, 1.1), "axle_scale": (0.9, 1.2)}
    result = fit(load_profile("didi"), rows, bounds, runs=1, seed=0, max_generations=12, search=search)
    assert result.start_loss > 0.05  # the shipped DIDI does not fit this table
    assert result.best_loss < 0.05 * result.start_loss
    assert result.best == pytest.approx(known, rel=0.01)
    assert all(
        r.within
        for r in residuals(rows, simulate_table(with_parameters(load_profile("didi"), result.best), rows, 1))
    )


def test_out_of_time_keeps_the_start_and_stops(tmp_path: Path) -> None:
    rows = _table_of({"rolling_diameter_scale": 1.03}, runs=1)
    result = fit(
        load_profile("didi"),
        rows,
        {"rolling_diameter_scale": (0.9, 1.1)},
        runs=1,
        seed=0,
        out_of_time=lambda: True,
    )
    assert result.evaluations == 1 and result.best == result.start and not result.converged


def test_cli_writes_the_fitted_profile(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    table = tmp_path / "mine.csv"
    rows = _table_of({"rolling_diameter_scale": 1.03}, runs=1)
    table.write_text(
        HEADER
        + "\n"
        + "".join(f"translate,200,5,lejon2006,sample,{r.m[0]},,,{r.b[0]},,,1\n" for r in rows[:1])
    )
    out = tmp_path / "fitted.toml"
    argv = ["fit", "--measurements", str(table), "--parameters", "rolling_diameter_scale", "--runs", "1"]
    assert main([*argv, "--budget", "2", "--out", str(out)]) == 0
    printed = capsys.readouterr()
    assert "| rolling_diameter_scale | 0.9..1.1 | 0.9997 |" in printed.out
    assert "| translate 200 P5 lejon2006/sample | M x_cm |" in printed.out
    assert "fit [" in printed.err and "eval 1 " in printed.err
    loss = re.search(r"Loss ([\d.]+) → ([\d.]+)", printed.out)
    assert loss and float(loss.group(2)) < float(loss.group(1))  # the budget gives DE a few evaluations
    after = re.search(r"\| rolling_diameter_scale \| 0.9..1.1 \| 0.9997 \| ([\d.]+) \|", printed.out)
    assert after and load_profile(str(out)).sim.rolling_diameter_scale == pytest.approx(float(after.group(1)))
    assert main([*argv, "--runs", "0"]) == 2
    assert main(["fit", "--profile", "nxt", "--measurements", "table_4_1", "--budget", "1"]) == 2
    assert "velocity_vector gives 0 ticks per time base at level 0" in capsys.readouterr().err
    assert main(["fit", "--measurements", "/nonexistent.csv"]) == 2
    assert main(["fit", "--measurements", "table_4_1", "--means-only", "table_4_3"]) == 2
    assert "means_only: 'table_4_3' is not one of the --measurements tables" in capsys.readouterr().err
    assert main(["fit", "--measurements", "table_4_1", "--runs", "10", "--max-runs", "5"]) == 2


def test_a_seed_cell_simulates_as_lejon_calibrate_runs_it() -> None:
    # the 2006 software had no MoveMentor: the fit drives its cells as the calibration does
    rows = [r for r in read_table("table_4_1") if r.power == 3 and r.size == 200]
    rows += [r for r in read_table("table_4_2") if r.power == 5 and r.size == 50]
    cal = calibrate(load_profile("didi"), seeds=2)
    lejon = next(c for c in cal.translate if c.power == 3 and c.target == 200)
    nav = next(c for c in cal.open_translate if c.power == 5 and c.target == 50)
    got = simulate_table(load_profile("didi"), rows, 2)
    assert (got[0].m[0], got[0].b[0]) == pytest.approx((lejon.sim_m, lejon.sim_b), abs=1e-9)
    assert (got[1].m[0], got[1].b[0]) == pytest.approx((nav.sim_m, nav.sim_b), abs=1e-9)


def test_calibrate_from_another_first_seed_holds_out_the_fit_s_robots() -> None:
    didi = load_profile("didi")
    both, first, second = calibrate(didi, 2), calibrate(didi, 1), calibrate(didi, 1, first_seed=1)
    for b, one, two in zip(both.translate, first.translate, second.translate, strict=True):
        assert b.sim_m == pytest.approx((one.sim_m + two.sim_m) / 2, abs=1e-9)
    assert main(["calibrate", "--seeds", "1", "--first-seed", "-1"]) == 2
