"""`lejon umbmark` through the daemon (lockstep DIDI over zenoh on loopback): a tiny square."""

from __future__ import annotations

import asyncio
import json
from pathlib import Path

import pytest

from lejon_bus.client import LejonClient
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from services.calibration.umbmark.core import simulate_umbmark
from services.calibration.umbmark.procedure import run_umbmark
from services.cli.main import main

DIDI = load_profile("didi")


@pytest.mark.asyncio
async def test_umbmark_over_the_bus_gives_the_harness_numbers(daemon: BusOptions, seed: int) -> None:
    async with LejonClient("didi", daemon) as client:
        result = await run_umbmark(client, 20.0, 1, DIDI.axle_cm, timeout=60.0)
    expected = simulate_umbmark(DIDI, 20.0, 1, seed=seed)
    assert len(result.cw) == len(result.ccw) == 1
    # the second run starts where the first came to rest: the same numbers as the harness (the
    # first run's start is the first truth the client saw: in lockstep the simulator's sample 0
    # may go out before the client's subscription is matched)
    assert result.ccw[0] == pytest.approx(expected.ccw[0], abs=1e-9)  # composed in another order
    # each figure as the odometry measured it, what the exact estimate fits: the harness's too
    assert len(result.ccw_figures[0]) == 8
    for got, want in zip(result.ccw_figures[0], expected.ccw_figures[0], strict=True):
        assert (got.x_cm, got.y_cm, got.theta_deg) == pytest.approx(
            (want.x_cm, want.y_cm, want.theta_deg), abs=1e-9
        )
    assert result.cw[0] == pytest.approx(expected.cw[0], abs=1.0)
    assert 0 < result.e_max_syst_cm < 20.0


@pytest.mark.asyncio
async def test_umbmark_asks_for_a_real_robots_end_position(daemon: BusOptions) -> None:
    asked: list[tuple[str, int]] = []

    async def ask(direction: str, k: int) -> tuple[float, float]:
        asked.append((direction, k))
        return (1.0, -2.0) if direction == "cw" else (0.5, 0.5)

    async with LejonClient("didi", daemon) as client:
        result = await run_umbmark(client, 20.0, 1, DIDI.axle_cm, ask=ask, timeout=60.0)  # type: ignore[arg-type]
    assert asked == [("cw", 0), ("ccw", 0)]
    # the odometry of the first run starts at (0, 0): ε = typed − odometric end position
    assert result.cw[0][0] != 1.0 and abs(result.cw[0][0] - 1.0) < 20.0


def test_the_cli_writes_the_corrected_profile_the_json_and_the_plot(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], endpoint: str
) -> None:
    from services.daemon import running_services

    out, data, png = tmp_path / "didi-umb.toml", tmp_path / "umb.json", tmp_path / "umb.png"

    async def scenario() -> int:
        options = BusOptions.for_daemon(listen=(endpoint,))
        async with running_services("didi", "didi", mode="lockstep", seed=3, bus=options):
            argv = [
                "umbmark",
                "--side",
                "20",
                "--runs",
                "1",
                "--turns",
                "1",
                "--laps",
                "1",
                "--connect",
                endpoint,
            ]
            return await asyncio.to_thread(
                main, [*argv, "--out", str(out), "--json", str(data), "--plot", str(png)]
            )

    assert asyncio.run(scenario()) == 0
    printed = capsys.readouterr().out
    assert "E_max,syst = " in printed and "E_d = D_R/D_L = " in printed and "| cw | 1 |" in printed
    assert "| ccw | 1 | " in printed and "turns " in printed  # the turn run's row and its scatter
    assert len(json.loads(data.read_text())["turn_ccw"]) == 1
    fixed = load_profile(str(out))
    recorded = json.loads(data.read_text())
    assert fixed.axle_effective_cm == pytest.approx(DIDI.axle_cm * recorded["e_b"], rel=1e-4)
    left, right = fixed.wheel_diameter_left_cm, fixed.wheel_diameter_right_cm
    assert left is not None and right is not None and right / left == pytest.approx(recorded["e_d"], rel=1e-4)
    assert fixed.sim == DIDI.sim and png.read_bytes()[:4] == b"\x89PNG"
    assert main(["umbmark", "--runs", "0"]) == 2
    assert main(["umbmark", "--turns", "-1"]) == 2 and main(["umbmark", "--laps", "0"]) == 2


@pytest.mark.asyncio
async def test_more_runs_than_a_path_holds_go_in_queued_paths(
    daemon: BusOptions, seed: int, monkeypatch: pytest.MonkeyPatch
) -> None:
    from services.calibration.umbmark import procedure

    assert procedure._path_figures() == 1000  # SubmitPath.figures' limit: 125 runs per path
    monkeypatch.setattr(procedure, "_path_figures", lambda: 16)  # two runs per path here
    async with LejonClient("didi", daemon) as client:
        result = await run_umbmark(client, 20.0, 2, DIDI.axle_cm, timeout=60.0)
    expected = simulate_umbmark(DIDI, 20.0, 2, seed=seed)
    assert len(result.cw) == len(result.ccw) == 2 and len(result.ccw_figures) == 2
    # the second path runs on from where the first ended, as one path would
    for got, want in zip(result.ccw, expected.ccw, strict=True):
        assert got == pytest.approx(want, abs=1e-6)


@pytest.mark.asyncio
async def test_turn_runs_over_the_bus_give_the_harness_numbers(daemon: BusOptions, seed: int) -> None:
    async with LejonClient("didi", daemon) as client:
        result = await run_umbmark(client, 20.0, 1, DIDI.axle_cm, turns=2, laps=2, timeout=60.0)
    expected = simulate_umbmark(DIDI, 20.0, 1, seed=seed, turns=2, laps=2)
    # after the squares, a warm-up and two turn runs of two laps each way, one after the other
    assert len(result.turn_cw) == len(result.turn_ccw) == 2 and len(result.cw_theta) == 1
    assert result.turn_cw == pytest.approx(expected.turn_cw, abs=1e-9)
    assert result.turn_ccw == pytest.approx(expected.turn_ccw, abs=1e-9)
    assert result.ccw_theta == pytest.approx(expected.ccw_theta, abs=1e-9)
    assert result.turn_ccw_figures[0][0].theta_deg == pytest.approx(
        expected.turn_ccw_figures[0][0].theta_deg, abs=1e-9
    )
    assert abs(result.turn_ccw_figures[0][0].theta_deg - 720.0) < 20.0  # unwrapped: two laps


@pytest.mark.asyncio
async def test_umbmark_asks_for_a_real_robots_turn_headings(daemon: BusOptions) -> None:
    asked: list[tuple[str, str, int]] = []

    async def ask(direction: str, k: int) -> tuple[float, float]:
        return (0.0, 0.0)

    async def mark(direction: str) -> None:
        asked.append(("mark", direction, -1))

    async def heading(direction: str, k: int) -> float:
        asked.append(("heading", direction, k))
        return 3.0 * (k + 1)  # from the mark: 3° after the first run, 6° after the second

    async with LejonClient("didi", daemon) as client:
        result = await run_umbmark(
            client,
            20.0,
            1,
            DIDI.axle_cm,
            ask=ask,
            turns=2,
            laps=1,
            ask_mark=mark,
            ask_heading=heading,
            timeout=60.0,
        )
    assert asked == [
        (kind, d, k) for d in ("cw", "ccw") for kind, k in (("mark", -1), ("heading", 0), ("heading", 1))
    ]
    # each run's error: the measured change (3° each) minus the odometric one (−360° + a few)
    for errors, runs in (
        (result.turn_cw, result.turn_cw_figures),
        (result.turn_ccw, result.turn_ccw_figures),
    ):
        for e, run in zip(errors, runs, strict=True):
            assert e == pytest.approx((3.0 - run[0].theta_deg + 180.0) % 360.0 - 180.0, abs=1e-9)
    assert result.cw_theta == () and len(result.cw) == 1  # a tape gives no square heading
