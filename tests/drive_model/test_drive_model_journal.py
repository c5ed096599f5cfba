"""The journal (sqlite3 on disk) and DriveModelCore.restore: after a crash, ids go on, every
figure accepted and not ended gets exactly one `failed`, nothing starts, the pose is restored and
marked uncertain."""

from pathlib import Path

import pytest

from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.drive import Accepted, MotionEvent, PathStatus, ResetPose, StatusRequest, SubmitPath
from schemas.figures import Rotate, Translate
from schemas.steer import SteeringFinished, SteerSetup
from services.drive_model import journal as journal_module
from services.drive_model.core import RESTARTED, DriveModelCore, Effect
from services.drive_model.history import PathRecord
from services.drive_model.journal import Journal

DIDI = load_profile("didi")


def journaled(core: DriveModelCore, journal: Journal, effects: list[Effect]) -> list[Effect]:
    """What the service does with every batch: write it before it is published."""
    events = [e for e in effects if isinstance(e, MotionEvent)]
    accepted = {e.command_id: p for e in events if e.kind == "accepted" and (p := core.path(e.command_id))}
    journal.record(events, accepted, core.issued, core.base_pose)
    return effects


def restarted(path: Path) -> tuple[DriveModelCore, list[Effect]]:
    journal = Journal(path)
    recovered = journal.load()
    core = DriveModelCore(DIDI)
    effects = journaled(core, journal, core.restore(recovered.issued, recovered.pose, recovered.paths))
    journal.close()
    return core, effects


def test_a_crash_fails_each_unfinished_figure_once_and_ids_go_on(tmp_path: Path) -> None:
    db = tmp_path / "didi.sqlite3"
    journal = Journal(db)
    core = DriveModelCore(DIDI)
    core.on_presence(steerer=True, rcx=True)
    for request in (SubmitPath([Translate(50.0), Rotate(90.0)]), SubmitPath([Translate(10.0)], "mine")):
        reply, effects = core.submit(request)
        assert isinstance(reply, Accepted)
        journaled(core, journal, effects)
    done = core.on_finished(SteeringFinished(9, "cmd-1", 0, 9, Pose(50.0), WheelPair(60, 60)))
    journaled(core, journal, done)  # cmd-1[0] finished, cmd-1[1] runs, `mine` waits
    journal.close()  # the crash: nothing else is written

    core, effects = restarted(db)
    failed = [(e.kind, e.command_id, e.figure_index, e.reason) for e in effects if isinstance(e, MotionEvent)]
    assert failed == [("failed", "cmd-1", 1, RESTARTED), ("failed", "mine", 0, RESTARTED)]
    assert not any(isinstance(e, SteerSetup) for e in effects)  # nothing starts by itself
    core.on_presence(steerer=True, rcx=True)
    state = core.drive_state()
    assert (state.state, state.current, state.queue) == ("IDLE", None, [])
    assert state.pose == Pose(50.0) and state.pose_uncertain
    core.control(ResetPose())  # someone measured the robot again
    assert core.drive_state().pose == Pose() and not core.drive_state().pose_uncertain
    reply, _ = core.submit(SubmitPath([Translate(10.0)]))
    assert isinstance(reply, Accepted) and reply.command_id == "cmd-2"  # never cmd-1 again
    status = core.status(StatusRequest("cmd-1"))
    assert isinstance(status, PathStatus) and [e.kind for e in status.terminal] == ["finished", "failed"]

    core, effects = restarted(db)  # a second restart: those figures have their one `failed` already
    assert effects == []


def test_a_retry_after_the_restart_answers_the_outcome(tmp_path: Path) -> None:
    db = tmp_path / "didi.sqlite3"
    journal = Journal(db)
    core = DriveModelCore(DIDI)  # nobody alive: the path waits
    _, effects = core.submit(SubmitPath([Translate(10.0)], "retry-me"))
    journaled(core, journal, effects)
    journal.close()
    core, _ = restarted(db)
    reply, effects = core.submit(SubmitPath([Translate(10.0)], "retry-me"))
    assert effects == [] and isinstance(reply, Accepted)
    assert [(e.kind, e.reason) for e in reply.terminal] == [("failed", RESTARTED)]


def test_the_journal_keeps_the_newest_paths_only(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    journal = Journal(tmp_path / "x.sqlite3")
    for i in range(5):
        path = PathRecord(f"p{i}", [Translate(1.0)], Accepted(f"p{i}", 0, 1))
        journal.record([MotionEvent("accepted", f"p{i}", 0, Pose(), Pose())], {f"p{i}": path}, i, Pose(i))
    monkeypatch.setattr(journal_module, "HISTORY_PATHS", 2)
    recovered = journal.load()
    journal.close()
    assert [p.command_id for p in recovered.paths] == ["p3", "p4"]
    assert (recovered.issued, recovered.pose) == (4, Pose(4.0))
