"""`lejon eval --recording`: the three errors per figure from a recorded lockstep run equal `lejon
eval`'s of the same robot (seed) driving the same path in a fresh simulation; a measured end pose
file stands for the truth."""

from __future__ import annotations

import json
from pathlib import Path

import msgspec
import pytest
from msgspec.structs import astuple
from recorded import Run, caught_up, daemon, drive, held_past_setups, recording

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.rcx import TruthPose
from services.cli.main import main
from services.evaluation.run import Errors, evaluate, figure_path
from services.harness.course import COURSE
from services.recording.evaluate import FigureEnd, figure_ends, read_measured
from services.recording.read import Recorded, Recording, read_recording

SEED = 3
POWER = 5


async def _record(tmp_path: Path, figure: str, size: float) -> Path:
    out = tmp_path / f"{figure}.mcap"
    run = Run()
    async with daemon(["didi"], seed=SEED) as endpoint, recording(endpoint, ["didi"], out) as recorder:
        await drive(endpoint, ["didi"], figure_path(figure, size, POWER, COURSE), run)
        await recorder.until(caught_up(run.seen), timeout=10.0)
    return out


@pytest.mark.asyncio
async def test_that_the_truth_is_anchored_by_seq_whatever_order_the_keys_came_in(tmp_path: Path) -> None:
    """A daemon puts its events from another thread than its samples, so a recorder may take the
    `accepted` event after samples of the figure it started (seen under load), and a recording
    begun with the robot lacks sample 0: the truth is anchored on the first figure's start sample
    by seq, and comes out the same for every order of the keys."""
    recorded = read_recording(await _record(tmp_path, "translate", 100.0))
    as_recorded = figure_ends(recorded)
    accepted = next(m for m in recorded.messages if m.key.endswith("drive/event/accepted"))
    rest = [m for m in recorded.messages if m is not accepted and not _truth_of_sample(m, 0)]
    truths = [i for i, m in enumerate(rest) if m.key.endswith("rcx/truth")]
    late = [*rest[: truths[5] + 1], accepted, *rest[truths[5] + 1 :]]  # after six samples of motion
    reordered = figure_ends(Recording(messages=late, schemas=recorded.schemas))
    assert [e.truth for e in reordered] == [e.truth for e in as_recorded]
    assert reordered[-1].truth is not None and reordered[-1].truth.x_cm > 90.0


@pytest.mark.asyncio
async def test_that_the_targets_do_not_depend_on_when_the_events_came(tmp_path: Path) -> None:
    """A recorder may take a figure's `finished` event (the events' thread) after the next
    figure's set-up (the loop's), seen under load: each target is its first leg's end from the
    pose the figure's `started` event gives, not from the pose last seen at its set-up."""
    recorded = read_recording(await _record(tmp_path, "course", 0.0))
    as_recorded = figure_ends(recorded)
    late = held_past_setups(recorded.messages, ("drive/event/finished", "drive/report"))
    reordered = figure_ends(Recording(messages=late, schemas=recorded.schemas))
    assert len(as_recorded) == len(figure_path("course", 0.0, POWER, COURSE)) > 2
    assert [e.target for e in reordered] == [e.target for e in as_recorded]
    closed = as_recorded[-1].target  # the course is closed: back at the start, one turn further
    assert astuple(closed) == pytest.approx((0.0, 0.0, 360.0), abs=1e-9)


def _truth_of_sample(m: Recorded, seq: int) -> bool:
    return m.key.endswith("rcx/truth") and msgspec.json.decode(m.payload, type=TruthPose).seq == seq


def approx(e: Errors | None) -> object:
    assert e is not None
    return pytest.approx(list(e.as_dict().values()), abs=1e-9)


@pytest.mark.asyncio
@pytest.mark.parametrize(("figure", "size"), [("translate", 100.0), ("curve", 90.0), ("course", 0.0)])
async def test_that_eval_of_a_recording_equals_the_live_eval_of_the_same_run(
    tmp_path: Path, figure: str, size: float
) -> None:
    out = await _record(tmp_path, figure, size)
    ends = figure_ends(read_recording(out))
    live = evaluate(
        load_profile("didi"),
        controllers=["lejon"],
        figures=[figure],
        sizes={figure: [size]},
        powers=[POWER],
        runs=1,
        seed=SEED,
        course=COURSE,
    ).rows[0]
    assert len(ends) == len(figure_path(figure, size, POWER, COURSE))
    assert all(e.kind == "finished" for e in ends)
    last = ends[-1]  # the path's end: what a row of `lejon eval` measures
    assert last.truth is not None
    for got, want in [(last.target, live.target), (last.odometry, live.odometry), (last.truth, live.truth)]:
        assert astuple(got) == pytest.approx(astuple(want), abs=1e-9)
    assert list(last.truth_error.as_dict().values()) == approx(live.truth_error)  # type: ignore[union-attr]
    assert list(last.odometry_error.as_dict().values()) == approx(live.odometry_error)  # type: ignore[union-attr]
    assert list(last.control_error.as_dict().values()) == approx(live.control_error)
    assert sum(e.time_s or 0.0 for e in ends) == pytest.approx(live.time_s)
    assert live.truth_error.position_cm > 0.1  # a real error, not two zeros compared

    measured = tmp_path / "measured.txt"  # the true end poses, typed in as a person would
    lines = [f"{e.truth.x_cm!r}, {e.truth.y_cm!r} {e.truth.theta_deg!r}" for e in ends if e.truth]
    measured.write_text("# x y θ\n" + "\n".join(lines) + "\n")
    again = figure_ends(read_recording(out), read_measured(measured))
    assert [e.truth_error for e in again] == [e.truth_error for e in ends]


def test_that_a_measured_file_is_read_and_bad_lines_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "m.txt"
    path.write_text("3.5 -1.2\n\n# a comment\n100, 2, 1.5  # cm cm deg\n")
    assert read_measured(path) == [Pose(3.5, -1.2, 0.0), Pose(100.0, 2.0, 1.5)]
    path.write_text("1 2 3 4\n")
    with pytest.raises(InvalidInput, match="line 1"):
        read_measured(path)
    path.write_text("one two\n")
    with pytest.raises(InvalidInput, match="numbers"):
        read_measured(path)


@pytest.mark.asyncio
async def test_that_lejon_eval_recording_prints_each_figure(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    out = await _record(tmp_path, "rotate", 90.0)
    assert main(["eval", "--recording", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [f["kind"] for f in doc["figures"]] == ["finished"] and doc["complete"] is True
    ends: list[FigureEnd] = figure_ends(read_recording(out))
    assert doc["figures"][0] == json.loads(json.dumps(ends[0].as_dict()))
    assert main(["eval", "--recording", str(out)]) == 0
    text = capsys.readouterr().out
    assert "1 figures; truth from rcx/truth" in text and "finished" in text
    assert main(["eval", "--measured", str(out)]) == 2
    assert main(["eval", "--recording", str(out), "--plot", str(tmp_path / "plots")]) == 0
    assert (tmp_path / "plots" / "recording.png").stat().st_size > 10_000
