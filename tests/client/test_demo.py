"""`lejon demo --lockstep`: the course, the table's numbers against the in-process harness, the PNG."""

import asyncio
import contextlib
from collections.abc import AsyncIterator
from pathlib import Path
from typing import Any

import pytest

from lejon_bus.figures import compose
from lejon_bus.navigation import path_target_poses
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.drive import MotionEvent
from services import daemon
from services.cli.main import main
from services.harness import demo
from services.harness.course import COURSE
from services.harness.lockstep import simulate
from services.rcx_sim.service import LockstepTimeout

DIDI = load_profile("didi")
SEED = 5


def test_the_course_is_closed_and_holds_every_figure() -> None:
    end = path_target_poses(COURSE)[-1]
    assert (end.x_cm, end.y_cm, end.theta_deg) == pytest.approx((0.0, 0.0, 360.0), abs=1e-9)
    assert {type(f).__name__ for f in COURSE} == {"Translate", "Rotate", "Curve"}


@pytest.mark.asyncio
async def test_lockstep_demo_matches_the_harness_and_plots(tmp_path: Path) -> None:
    events: list[MotionEvent] = []
    run = await demo.run_demo(lockstep=True, seed=SEED, on_event=events.append, timeout=60.0)
    expected = simulate(DIDI, COURSE, seed=SEED)
    n = len(COURSE)
    assert [row.end for row in run.rows] == ["finished"] * n
    assert [row.commanded for row in run.rows] == path_target_poses(COURSE)
    assert run.rows[-1].odometric == expected.odometry  # bit for bit over the bus
    assert run.rows[-1].true == expected.truth
    truth = Pose()
    for row, figure in zip(run.rows, expected.figures, strict=True):
        truth = compose(truth, figure.truth)  # the harness gives each figure's truth relative to its start
        assert row.true is not None
        assert (row.true.x_cm, row.true.y_cm, row.true.theta_deg) == pytest.approx(
            (truth.x_cm, truth.y_cm, truth.theta_deg), abs=1e-9
        )
        assert row.odometry_error_cm == pytest.approx(
            ((row.odometric.x_cm - row.true.x_cm) ** 2 + (row.odometric.y_cm - row.true.y_cm) ** 2) ** 0.5
        )
    assert [e.kind for e in events] == ["accepted"] + ["started", "finished"] * n
    assert len(run.truth_track) > n and len(run.odometry_track) > n
    png = demo.plot(run, COURSE, tmp_path / "course.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_lejon_demo_prints_events_table_and_writes_the_png(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = tmp_path / "demo.png"
    assert main(["demo", "--lockstep", "--seed", str(SEED), "--out", str(out)]) == 0
    text = capsys.readouterr().out.splitlines()
    assert sum(line.startswith("finished  demo-course #") for line in text) == len(COURSE)
    header = next(i for i, line in enumerate(text) if line.lstrip().startswith("#  figure"))
    rows = text[header + 2 : header + 2 + len(COURSE)]
    assert [row.split()[1] for row in rows] == [
        "translate", "curve", "translate", "curve", "translate", "curve", "translate", "rotate",
    ]  # fmt: skip
    expected = simulate(DIDI, COURSE, seed=SEED)
    last = rows[-1].split()  # 7 rotate 90 finished, then commanded, odometric, true (x y θ), error
    assert last[:4] == ["7", "rotate", "90", "finished"]
    assert [float(v) for v in last[4:7]] == [0.0, 0.0, 360.0]
    o, t = expected.odometry, expected.truth
    assert [float(v) for v in last[7:10]] == [
        round(o.x_cm, 2) + 0.0,
        round(o.y_cm, 2) + 0.0,
        round(o.theta_deg, 1),
    ]
    assert [float(v) for v in last[10:13]] == [
        round(t.x_cm, 2) + 0.0,
        round(t.y_cm, 2) + 0.0,
        round(t.theta_deg, 1),
    ]
    assert text[-2].startswith("closure: odometry ends ")
    assert text[-1] == f"plot: {out}"
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


@pytest.mark.asyncio
async def test_a_failing_daemon_ends_the_demo_with_a_clear_error(monkeypatch: pytest.MonkeyPatch) -> None:
    """A service that dies (e.g. the RCX's lockstep timeout) ends the demo at once, not at its timeout."""
    real = daemon.running_services

    @contextlib.asynccontextmanager
    async def dying(*args: Any, **kwargs: Any) -> AsyncIterator[daemon.Running]:
        kwargs["services"] = "drive-model,rcx-sim"  # no steerer: no figure can run
        async with real(*args, **kwargs) as running:

            async def failed() -> BaseException:
                return LockstepTimeout("no motor command for sample 0 within 0.3 s")

            running.failed = failed  # type: ignore[method-assign]
            yield running

    monkeypatch.setattr(demo, "running_services", dying)
    with pytest.raises(demo.DemoFailed, match="the embedded daemon failed: LockstepTimeout"):
        await asyncio.wait_for(demo.run_demo(lockstep=True, timeout=30.0), 10.0)
