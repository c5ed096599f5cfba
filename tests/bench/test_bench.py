"""Each benchmark runs at tiny sizes and its JSON has the issue's keys (no timing assertion)."""

from __future__ import annotations

import json
from typing import Any

import msgspec
import pytest

from services.bench import batch, fleet, lockstep, loop, submit
from services.cli.main import main as lejon


def keys_of(rows: list[dict[str, Any]]) -> set[frozenset[str]]:
    return {frozenset(row) for row in rows}


def test_that_the_batch_json_has_machine_and_one_row_per_size(
    capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setattr(batch, "MIN_SECONDS", 0.0)
    assert lejon(["bench", "batch", "--json", "1", "3"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert set(out) == {"machine", "batch"}
    assert set(out["machine"]) == {"cores", "cpu"} and out["machine"]["cores"] >= 1
    assert [row["robots"] for row in out["batch"]] == [1, 3]
    assert keys_of(out["batch"]) == {frozenset({"robots", "robot_time_bases_per_s"})}
    assert all(row["robot_time_bases_per_s"] > 0 for row in out["batch"])


def test_that_sizes_without_a_benchmark_name_are_refused(capsys: pytest.CaptureFixture[str]) -> None:
    assert lejon(["bench", "--json", "3"]) == 2
    assert "invalid sizes" in capsys.readouterr().err


def test_that_a_batch_of_one_counts_every_time_base(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(batch, "MIN_SECONDS", 0.0)
    figure = batch.measure(1)
    assert figure.robots == 1 and figure.robot_time_bases_per_s > 0


@pytest.mark.asyncio
async def test_that_the_loop_benchmark_times_every_sample_in_every_topology() -> None:
    figures = [await loop.measure(t, 10, 5) for t in loop.TOPOLOGIES]
    rows = [json.loads(json.dumps(_plain(f))) for f in figures]
    assert keys_of(rows) == {
        frozenset({"topology", "time_base_ms", "median_ms", "p99_ms", "max_ms", "missed_share"})
    }
    assert [r["topology"] for r in rows] == ["one-process", "three-processes", "router"]
    assert all(0 < r["median_ms"] <= r["p99_ms"] <= r["max_ms"] and 0 <= r["missed_share"] <= 1 for r in rows)


@pytest.mark.asyncio
async def test_that_the_submit_benchmark_has_its_four_figures() -> None:
    figure = _plain(await submit.run([3]))
    assert set(figure) == {"accepted_median_ms", "accepted_p99_ms", "started_median_ms", "started_p99_ms"}
    assert figure["accepted_median_ms"] <= figure["started_median_ms"]


@pytest.mark.asyncio
async def test_that_the_lockstep_benchmark_has_its_topologies_and_floors() -> None:
    rows = [_plain(f) for f in await lockstep.run([20])]
    assert [r["topology"] for r in rows] == list(lockstep.TOPOLOGIES)
    assert list(lockstep.TOPOLOGIES) == [
        "in-process",
        "one-process",
        "three-processes",
        "zenoh-floor",
        "zenoh-floor-processes",
        "zenoh-floor-router",
    ]
    assert keys_of(rows) == {frozenset({"topology", "time_bases_per_s"})}
    assert all(r["time_bases_per_s"] > 0 for r in rows)


def _plain(struct: Any) -> dict[str, Any]:
    return dict(msgspec.to_builtins(struct))


@pytest.mark.asyncio
async def test_that_the_fleet_benchmark_reports_both_topologies(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(fleet, "WINDOW_S", 0.5)
    monkeypatch.setattr(fleet, "WARM_UP_S", 0.2)
    rows = [_plain(f) for f in await fleet.run([2])]
    assert [r["topology"] for r in rows] == ["peers", "router"]
    assert keys_of(rows) == {
        frozenset(
            {"topology", "max_robots", "p99_ms", "missed_share", "cpu_share_per_robot", "rss_mb_per_robot"}
        )
    }
    assert all(r["max_robots"] in (0, 2) and r["rss_mb_per_robot"] > 0 for r in rows)
    assert all(
        0.0 <= r["missed_share"] <= 1.0 and r["cpu_share_per_robot"] >= 0 for r in rows
    )  # ticks of 10 ms
