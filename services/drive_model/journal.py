"""The drive-model's journal on disk: what must outlive a crash (sqlite3 from the standard library).

It holds every accepted path (id, figures, the first reply), every terminal event, the id sequence
and the global pose. The service writes each batch of the core's effects before it answers or
publishes them, so an `Accepted` on the wire is always on disk; on a start it hands what it finds
to `DriveModelCore.restore`. One file per robot, `<state-dir>/<robot>.sqlite3`, in WAL mode; only
the last `HISTORY_PATHS` paths are kept.

A journal that cannot be opened or read (damaged, not a database, a bad row, a read-only mount,
a state dir that is a file) raises `JournalError` when it is opened, before any service starts,
with one sentence naming the file and the way out (`lejon journal check|repair`). A write that
fails later (the disk is full) raises `JournalError` too, and the write changes nothing.
"""

from __future__ import annotations

import contextlib
import errno
import os
import sqlite3
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TypeVar

import msgspec

from schemas.common import Pose
from schemas.drive import TERMINAL_EVENTS, Accepted, MotionEvent
from schemas.figures import Figure
from services.drive_model.history import HISTORY_PATHS, PathRecord

_SCHEMA = """
CREATE TABLE IF NOT EXISTS paths (
    seq INTEGER PRIMARY KEY AUTOINCREMENT,
    command_id TEXT UNIQUE NOT NULL,
    figures TEXT NOT NULL,
    accepted TEXT NOT NULL
);
CREATE TABLE IF NOT EXISTS terminal (
    command_id TEXT NOT NULL,
    figure_index INTEGER NOT NULL,
    event TEXT NOT NULL,
    PRIMARY KEY (command_id, figure_index)
);
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
"""

ISSUED_PREFIX = "cmd"
"""The daemon's ids are `cmd-N` (`DriveModelCore.id_prefix`): a repair goes on past every kept one."""
PRUNE_EVERY = 1000
"""Paths accepted between two prunings of the file."""

_FIGURES = msgspec.json.Decoder(list[Figure])
_ACCEPTED = msgspec.json.Decoder(Accepted)
_EVENT = msgspec.json.Decoder(MotionEvent)
_POSE = msgspec.json.Decoder(Pose)
T = TypeVar("T")


def default_state_dir() -> Path:
    """`$LEJON_STATE_DIR`, else `$XDG_STATE_HOME/lejon`, else `~/.local/state/lejon`."""
    if explicit := os.environ.get("LEJON_STATE_DIR"):
        return Path(explicit)
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "lejon"


class JournalError(Exception):
    """The journal cannot be read or written: `problem` says why, `str()` also the way out."""

    def __init__(self, path: Path, problem: str, way_out: str) -> None:
        problem = " ".join(problem.split())  # one line, whatever sqlite said
        super().__init__(f"the journal {path} {problem}: {way_out}")
        self.path = path
        self.problem = problem
        self.way_out = way_out


def _repair_hint(path: Path) -> str:
    robot = path.name.removesuffix(".sqlite3")
    return (
        f"run `lejon journal repair --state-dir {path.parent} --robot {robot}` (it moves the file "
        "aside and keeps the rows it can read), or move the file aside yourself"
    )


def _error(path: Path, error: BaseException) -> JournalError:
    """One sentence for what sqlite or the file system said, and what to do about it."""
    code = getattr(error, "sqlite_errorcode", None)
    name = getattr(error, "sqlite_errorname", "") or ""
    if code == sqlite3.SQLITE_FULL or (isinstance(error, OSError) and error.errno == errno.ENOSPC):
        return JournalError(
            path, f"cannot be written: disk full at {path.parent}", "free space there, then retry"
        )
    if name.startswith(("SQLITE_READONLY", "SQLITE_CANTOPEN")) or (
        isinstance(error, OSError) and error.errno in (errno.EROFS, errno.EACCES, errno.EPERM)
    ):
        return JournalError(
            path,
            f"cannot be opened for writing ({error})",
            f"make {path.parent} writable (is it mounted read-only?) or pass another --state-dir",
        )
    if isinstance(error, (NotADirectoryError, FileExistsError)):
        return JournalError(
            path,
            f"cannot be made: {path.parent} is not a directory",
            "move that file aside or pass another --state-dir",
        )
    return JournalError(path, f"is damaged ({error})", _repair_hint(path))


@dataclass(frozen=True)
class Recovered:
    """What a start finds in the journal."""

    issued: int
    pose: Pose
    paths: list[PathRecord]
    """In acceptance order, each with the terminal events it had."""


class Journal:
    """Opened writable and checked (`PRAGMA quick_check`, every row decoded): a journal that is
    not fit raises `JournalError` here, not halfway through a start."""

    def __init__(self, path: Path) -> None:
        self.path = path
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            self._db = sqlite3.connect(path, isolation_level=None)  # autocommit; batches use BEGIN
        except (OSError, sqlite3.Error) as error:
            raise _error(path, error) from error
        try:
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: durable across a process crash
            self._db.executescript(_SCHEMA)
            problems = [row for (row,) in self._db.execute("PRAGMA quick_check(3)")]
            if problems != ["ok"]:
                said = " ".join(" ".join(problems).replace("*** in database main ***", "").split())
                raise JournalError(path, f"is damaged ({said})", _repair_hint(path))
            self._read()  # every row decodes, or the start stops here
        except BaseException as error:
            self._db.close()
            if isinstance(error, JournalError):
                raise
            if isinstance(error, (OSError, sqlite3.Error)):
                raise _error(path, error) from error
            raise

    @classmethod
    def for_robot(cls, state_dir: Path, robot: str) -> Journal:
        return cls(journal_path(state_dir, robot))

    def load(self) -> Recovered:
        """Everything kept, after forgetting all but the newest HISTORY_PATHS paths."""
        with self._writing():
            self._prune()
        return self._read()

    def _read(self) -> Recovered:
        db = self._db
        meta = dict(db.execute("SELECT key, value FROM meta").fetchall())
        terminal: dict[str, dict[int, MotionEvent]] = {}
        for command_id, index, event in db.execute("SELECT command_id, figure_index, event FROM terminal"):
            terminal.setdefault(command_id, {})[index] = self._decode(_EVENT, event, f"terminal {command_id}")
        paths = [
            PathRecord(
                cid,
                self._decode(_FIGURES, figures, f"path {cid}"),
                self._decode(_ACCEPTED, accepted, f"path {cid}"),
                terminal.get(cid, {}),
            )
            for cid, figures, accepted in db.execute(
                "SELECT command_id, figures, accepted FROM paths ORDER BY seq"
            )
        ]
        pose = self._decode(_POSE, meta["pose"], "meta pose") if "pose" in meta else Pose()
        try:
            issued = int(meta.get("issued", "0"))
        except ValueError as error:
            raise JournalError(
                self.path, f"is damaged (meta issued: {error})", _repair_hint(self.path)
            ) from error
        return Recovered(issued, pose, paths)

    def _decode(self, decoder: msgspec.json.Decoder[T], text: str | bytes, row: str) -> T:
        try:
            return decoder.decode(text)
        except (msgspec.DecodeError, TypeError) as error:
            raise JournalError(
                self.path, f"is damaged (row {row}: {error})", _repair_hint(self.path)
            ) from error

    @contextlib.contextmanager
    def _writing(self) -> Iterator[None]:
        """One transaction; a failed write (disk full, a read-only mount) rolls back and raises
        `JournalError`: the file is as it was."""
        try:
            with _transaction(self._db):
                yield
        except (OSError, sqlite3.Error) as error:
            raise _error(self.path, error) from error

    def admit(self, path: PathRecord, issued: int) -> None:
        """A path about to be accepted, and the id sequence, before the core queues it: should
        this fail (`JournalError`), the submit is refused and nothing has changed."""
        with self._writing():
            self._insert_path(path)
            self._db.execute("INSERT OR REPLACE INTO meta (key, value) VALUES ('issued', ?)", (str(issued),))

    def _insert_path(self, path: PathRecord) -> None:
        row = self._db.execute(
            "INSERT OR IGNORE INTO paths (command_id, figures, accepted) VALUES (?, ?, ?)",
            (path.command_id, msgspec.json.encode(path.figures), msgspec.json.encode(path.accepted)),
        ).lastrowid
        if row is not None and row % PRUNE_EVERY == 0:
            self._prune()

    def record(
        self, events: list[MotionEvent], paths: dict[str, PathRecord], issued: int, pose: Pose
    ) -> None:
        """One batch in one transaction: the paths just accepted, the terminal events, the id
        sequence and the global pose (`paths`: the records of the `accepted` events' ids)."""
        db = self._db
        with self._writing():
            for event in events:
                if event.kind == "accepted" and (path := paths.get(event.command_id)) is not None:
                    self._insert_path(path)
                elif event.kind in TERMINAL_EVENTS:
                    db.execute(
                        "INSERT OR IGNORE INTO terminal (command_id, figure_index, event) VALUES (?, ?, ?)",
                        (event.command_id, event.figure_index, msgspec.json.encode(event)),
                    )
            db.executemany(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                [("issued", str(issued)), ("pose", msgspec.json.encode(pose).decode())],
            )

    def _prune(self) -> None:
        """Forget all but the newest HISTORY_PATHS paths (inside the caller's transaction)."""
        self._db.execute("DELETE FROM paths WHERE seq <= (SELECT MAX(seq) FROM paths) - ?", (HISTORY_PATHS,))
        self._db.execute("DELETE FROM terminal WHERE command_id NOT IN (SELECT command_id FROM paths)")

    def close(self) -> None:
        self._db.close()


class _transaction:
    """BEGIN … COMMIT (ROLLBACK on an error) on an autocommit connection."""

    def __init__(self, db: sqlite3.Connection) -> None:
        self.db = db

    def __enter__(self) -> None:
        self.db.execute("BEGIN")

    def __exit__(self, kind: object, *rest: object) -> None:
        if kind is None:
            try:
                self.db.execute("COMMIT")
                return
            except sqlite3.Error:
                self._rollback()
                raise
        self._rollback()

    def _rollback(self) -> None:
        if self.db.in_transaction:
            with contextlib.suppress(sqlite3.Error):  # the first error is the one to tell
                self.db.execute("ROLLBACK")


def journal_path(state_dir: Path, robot: str) -> Path:
    """`<state-dir>/<robot>.sqlite3`."""
    return state_dir / f"{robot}.sqlite3"


@dataclass(frozen=True)
class Repaired:
    """What `repair` did: where the damaged file went and what the fresh journal kept of it."""

    aside: Path
    paths: int
    terminal: int
    issued: int
    unreadable: int
    """Rows that could not be read or decoded, and were left behind."""


def check(path: Path) -> Recovered:
    """Open the journal as a start does (and close it): `JournalError` when it is not fit."""
    journal = Journal(path)
    try:
        return journal._read()
    finally:
        journal.close()


def repair(path: Path, stamp: str) -> Repaired:
    """Move the damaged journal aside (`<file>.damaged-<stamp>`, with its -wal and -shm) and start
    a fresh one at `path` with every row of the old one that still reads and decodes: the paths
    and their terminal events (a path without one is failed "drive-model restarted" at the next
    start, as after any crash) and the id sequence, at least past every kept `cmd-N`, so that no
    id is issued twice. A file that is no database at all keeps nothing. Raises `JournalError`
    when the directory is the problem (read-only, a file): moving the file would not help."""
    aside = path.with_name(f"{path.name}.damaged-{stamp}")
    if not path.parent.is_dir():
        raise _error(path, NotADirectoryError(str(path.parent)))
    try:
        for suffix in ("", "-wal", "-shm"):
            if (old := Path(f"{path}{suffix}")).exists():
                old.rename(Path(f"{aside}{suffix}"))
    except OSError as error:
        raise _error(path, error) from error
    rows, unreadable = _salvage(aside)
    fresh = Journal(path)
    try:
        with fresh._writing():
            for cid, figures, accepted in rows.paths:
                fresh._db.execute(
                    "INSERT OR IGNORE INTO paths (command_id, figures, accepted) VALUES (?, ?, ?)",
                    (cid, figures, accepted),
                )
            kept = {cid for cid, _, _ in rows.paths}
            terminal = [row for row in rows.terminal if row[0] in kept]
            fresh._db.executemany(
                "INSERT OR IGNORE INTO terminal (command_id, figure_index, event) VALUES (?, ?, ?)", terminal
            )
            fresh._db.executemany(
                "INSERT OR REPLACE INTO meta (key, value) VALUES (?, ?)",
                [("issued", str(rows.issued))] + ([("pose", rows.pose)] if rows.pose is not None else []),
            )
        fresh._read()
    finally:
        fresh.close()
    return Repaired(aside, len(rows.paths), len(terminal), rows.issued, unreadable)


@dataclass
class _Rows:
    paths: list[tuple[str, bytes, bytes]]
    terminal: list[tuple[str, int, bytes]]
    issued: int
    pose: str | None


def _salvage(file: Path) -> tuple[_Rows, int]:
    """Every row of a damaged journal that reads and decodes, and how many did not."""
    rows = _Rows([], [], 0, None)
    unreadable = 0
    try:
        db = sqlite3.connect(f"file:{file}?mode=ro", uri=True)
    except sqlite3.Error:
        return _Rows([], [], 0, None), 0
    try:
        for cid, figures, accepted in _rows(
            db, "SELECT command_id, figures, accepted FROM paths ORDER BY seq"
        ):
            try:
                _FIGURES.decode(figures), _ACCEPTED.decode(accepted)
                rows.paths.append((str(cid), _bytes(figures), _bytes(accepted)))
            except (msgspec.DecodeError, TypeError):
                unreadable += 1
        for cid, index, event in _rows(db, "SELECT command_id, figure_index, event FROM terminal"):
            try:
                _EVENT.decode(event)
                rows.terminal.append((str(cid), int(index), _bytes(event)))
            except (msgspec.DecodeError, TypeError, ValueError):
                unreadable += 1
        meta = dict(_rows(db, "SELECT key, value FROM meta"))
    finally:
        db.close()
    try:
        rows.issued = int(meta.get("issued", 0))
    except (TypeError, ValueError):
        unreadable += 1
    try:
        if "pose" in meta:
            _POSE.decode(meta["pose"])
            rows.pose = str(meta["pose"])
    except (msgspec.DecodeError, TypeError):
        unreadable += 1
    for cid, _, _ in rows.paths:  # never issue a kept id again, whatever the meta said
        head, _, number = cid.rpartition("-")
        if head == ISSUED_PREFIX and number.isdigit():
            rows.issued = max(rows.issued, int(number))
    return rows, unreadable


def _rows(db: sqlite3.Connection, query: str) -> list[tuple[Any, ...]]:
    """The rows of `query` up to the first that cannot be read (none if the table cannot be)."""
    out: list[tuple[Any, ...]] = []
    try:
        for row in db.execute(query):
            out.append(tuple(row))
    except sqlite3.Error:
        pass
    return out


def _bytes(value: object) -> bytes:
    if isinstance(value, bytes):
        return value
    if isinstance(value, str):
        return value.encode()
    raise TypeError(f"not text: {type(value).__name__}")
