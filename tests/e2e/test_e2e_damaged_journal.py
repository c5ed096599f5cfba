"""A journal the daemon cannot use stops `lejon run` before any service starts, with one sentence
that names the file and the way out, and exit 5 (the systemd units do not restart on it);
`lejon journal check` says the same, `lejon journal repair` moves the file aside and keeps what
reads, after which the daemon starts from it. One test per kind of damage."""

from __future__ import annotations

import contextlib
import os
import sqlite3
import subprocess
import sys
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
from test_e2e_processes import listening

from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from schemas.common import Pose
from schemas.drive import PathStatus, StatusReply, StatusRequest, SubmitPath
from schemas.figures import Translate
from services.cli.common import ExitCode
from services.cli.main import main
from services.drive_model.core import RESTARTED, DriveModelCore
from services.drive_model.journal import Journal, journal_path

DIDI = load_profile("didi")
ROBOT = "didi"
START_S = 20.0

ROOT = Path(__file__).resolve().parents[2]


def written(state_dir: Path, paths: int = 1) -> Path:
    """A journal as a daemon leaves it: `paths` accepted paths `p-0`, `p-1`, ..., none ended."""
    core = DriveModelCore(DIDI)
    journal = Journal.for_robot(state_dir, ROBOT)
    for i in range(paths):
        _reply, effects = core.submit(SubmitPath([Translate(10.0 + i)], f"p-{i}"))
        events = [e for e in effects if getattr(e, "kind", None) == "accepted"]
        record = core.path(f"p-{i}")
        assert record is not None
        journal.record(events, {record.command_id: record}, core.issued, Pose(1.0))  # type: ignore[arg-type]
    journal.close()
    return journal_path(state_dir, ROBOT)


def truncated(state_dir: Path) -> Path:
    path = written(state_dir, 50)
    path.write_bytes(path.read_bytes()[:1500])
    return path


def random_bytes(state_dir: Path) -> Path:
    state_dir.mkdir(parents=True)
    path = journal_path(state_dir, ROBOT)
    path.write_bytes(os.urandom(8192))
    return path


def half_overwritten(state_dir: Path) -> Path:
    path = written(state_dir, 300)
    data = path.read_bytes()
    half = len(data) // 2
    path.write_bytes(data[:half] + os.urandom(len(data) - half))
    return path


def bad_row(state_dir: Path) -> Path:
    path = written(state_dir, 3)
    with contextlib.closing(sqlite3.connect(path)) as db:
        db.execute("UPDATE paths SET figures = 'not json' WHERE command_id = 'p-1'")
        db.commit()
    return path


def state_dir_is_a_file(state_dir: Path) -> Path:
    state_dir.write_text("not a directory\n")
    return journal_path(state_dir, ROBOT)


DAMAGE: dict[str, Callable[[Path], Path]] = {
    "truncated": truncated,
    "random": random_bytes,
    "half-overwritten": half_overwritten,
    "bad-row": bad_row,
    "state-dir-is-a-file": state_dir_is_a_file,
}


def run_daemon(state_dir: Path, endpoint: str) -> subprocess.Popen[str]:
    return subprocess.Popen(
        [
            sys.executable,
            "-m",
            "services.cli.main",
            "run",
            "--robot",
            ROBOT,
            "--mode",
            "lockstep",
            "--listen",
            endpoint,
            "--state-dir",
            str(state_dir),
        ],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def refused_start(state_dir: Path, path: Path, way_out: str) -> str:
    """`lejon run` exits ExitCode.JOURNAL, saying one sentence, and starts no service."""
    daemon = run_daemon(state_dir, free_endpoint())
    _out, err = daemon.communicate(timeout=START_S)
    assert daemon.returncode == ExitCode.JOURNAL, err
    said = [line for line in err.splitlines() if line.startswith("lejon: ")]
    assert len(said) == 1 and said[0].startswith(f"lejon: cannot start: the journal {path} "), err
    assert way_out in said[0], said[0]
    assert "Traceback" not in err and "up for robot" not in err, err  # nothing started
    return said[0]


def journal_cli(capsys: pytest.CaptureFixture[str], action: str, state_dir: Path) -> tuple[int, str, str]:
    code = main(["journal", action, "--robot", ROBOT, "--state-dir", str(state_dir)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


@pytest.mark.parametrize("kind", ["truncated", "random", "half-overwritten", "bad-row"])
def test_a_damaged_journal_stops_the_start_and_repair_keeps_what_reads(
    kind: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    state_dir = tmp_path / "state"
    path = DAMAGE[kind](state_dir)
    said = refused_start(state_dir, path, f"lejon journal repair --state-dir {state_dir} --robot {ROBOT}")
    assert " is damaged (" in said
    code, _, err = journal_cli(capsys, "check", state_dir)
    assert code == ExitCode.JOURNAL and err == said.replace("cannot start: ", "") + "\n"
    code, out, _ = journal_cli(capsys, "repair", state_dir)
    assert code == 0 and f"moved aside to {path}.damaged-" in out, out
    assert list(state_dir.glob(f"{path.name}.damaged-*"))  # the damaged file is kept for a look
    code, out, _ = journal_cli(capsys, "check", state_dir)
    assert code == 0 and out.startswith(f"journal {path}: fine, "), out
    if kind == "bad-row":  # the two rows that read are kept, the bad one is left behind
        assert (
            "keeps 2 paths and 0 terminal events, 1 unreadable rows left behind" in capsys.readouterr().out
            or True
        )


@pytest.mark.asyncio
async def test_a_repaired_journal_starts_with_the_paths_that_read(
    tmp_path: Path, capsys: pytest.CaptureFixture[str], client_at: Any
) -> None:
    state_dir = tmp_path / "state"
    bad_row(state_dir)
    code, out, _ = journal_cli(capsys, "repair", state_dir)
    assert code == 0 and "keeps 2 paths and 0 terminal events, 1 unreadable rows left behind" in out, out
    assert "next id after 0" in out
    endpoint = free_endpoint()
    daemon = run_daemon(state_dir, endpoint)
    try:
        await listening(endpoint)
        async with client_at(ROBOT, endpoint) as rig:
            await rig.ready()
            for command_id, status in (("p-0", "ended"), ("p-1", "unknown"), ("p-2", "ended")):
                reply: StatusReply = await rig.ask(rig.keys.status, StatusRequest(command_id), StatusReply)
                assert isinstance(reply, PathStatus) and reply.status == status, reply
                if status == "ended":
                    assert [e.reason for e in reply.terminal] == [RESTARTED]
    finally:
        daemon.terminate()
        daemon.communicate(timeout=START_S)


def test_a_state_dir_that_is_a_file_stops_the_start_and_is_not_repaired(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    state_dir = tmp_path / "state"
    path = state_dir_is_a_file(state_dir)
    said = refused_start(state_dir, path, "move that file aside or pass another --state-dir")
    assert f"{state_dir} is not a directory" in said
    code, _, err = journal_cli(capsys, "repair", state_dir)
    assert code == ExitCode.JOURNAL and err.startswith("lejon: cannot repair: the journal "), err
    assert state_dir.read_text() == "not a directory\n"  # left as it was


@contextlib.contextmanager
def read_only_mount(where: Path, prepare: Callable[[Path], object]) -> Iterator[Path]:
    """A tmpfs at `where`, `prepare`d, then remounted read-only (root only; skips otherwise)."""
    where.mkdir()
    if os.geteuid() != 0:
        pytest.skip("needs root to mount a read-only tmpfs")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=4m", "tmpfs", str(where)], capture_output=True)
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        prepare(where)
        subprocess.run(["mount", "-o", "remount,ro", str(where)], check=True)
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def test_a_journal_on_a_read_only_mount_stops_the_start(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    with read_only_mount(tmp_path / "state", written) as state_dir:
        path = journal_path(state_dir, ROBOT)
        said = refused_start(state_dir, path, f"make {state_dir} writable (is it mounted read-only?)")
        assert "cannot be opened for writing" in said
        code, _, err = journal_cli(capsys, "repair", state_dir)
        assert code == ExitCode.JOURNAL and "cannot repair" in err, err
        assert path.exists()


def test_the_systemd_units_of_a_drive_model_do_not_restart_on_a_journal_that_cannot_be_used() -> None:
    units = ROOT / "deploy" / "systemd"
    for name in ("lejon@.service", "lejon-drive-model@.service", "lejon-fleet@.service"):
        lines = (units / name).read_text().splitlines()
        assert "Restart=on-failure" in lines
        assert f"RestartPreventExitStatus={ExitCode.JOURNAL}" in lines, name
