"""The drive-model's journal on disk: what must outlive a crash (sqlite3 from the standard library).

It holds every accepted path (id, figures, the first reply), every terminal event, the id sequence
and the global pose. The service writes each batch of the core's effects before it answers or
publishes them, so an `Accepted` on the wire is always on disk; on a start it hands what it finds
to `DriveModelCore.restore`. One file per robot, `<state-dir>/<robot>.sqlite3`, in WAL mode; only
the last `HISTORY_PATHS` paths are kept.
"""

from __future__ import annotations

import os
import sqlite3
from dataclasses import dataclass
from pathlib import Path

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

PRUNE_EVERY = 1000
"""Paths accepted between two prunings of the file."""

_FIGURES = msgspec.json.Decoder(list[Figure])
_ACCEPTED = msgspec.json.Decoder(Accepted)
_EVENT = msgspec.json.Decoder(MotionEvent)
_POSE = msgspec.json.Decoder(Pose)


def default_state_dir() -> Path:
    """`$LEJON_STATE_DIR`, else `$XDG_STATE_HOME/lejon`, else `~/.local/state/lejon`."""
    if explicit := os.environ.get("LEJON_STATE_DIR"):
        return Path(explicit)
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "lejon"


@dataclass(frozen=True)
class Recovered:
    """What a start finds in the journal."""

    issued: int
    pose: Pose
    paths: list[PathRecord]
    """In acceptance order, each with the terminal events it had."""


class Journal:
    def __init__(self, path: Path) -> None:
        path.parent.mkdir(parents=True, exist_ok=True)
        self.path = path
        self._db = sqlite3.connect(path, isolation_level=None)  # autocommit; batches use BEGIN
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=NORMAL")  # WAL + NORMAL: durable across a process crash
        self._db.executescript(_SCHEMA)

    @classmethod
    def for_robot(cls, state_dir: Path, robot: str) -> Journal:
        return cls(state_dir / f"{robot}.sqlite3")

    def load(self) -> Recovered:
        """Everything kept, after forgetting all but the newest HISTORY_PATHS paths."""
        db = self._db
        with _transaction(db):
            self._prune()
        meta = dict(db.execute("SELECT key, value FROM meta").fetchall())
        terminal: dict[str, dict[int, MotionEvent]] = {}
        for command_id, index, event in db.execute("SELECT command_id, figure_index, event FROM terminal"):
            terminal.setdefault(command_id, {})[index] = _EVENT.decode(event)
        paths = [
            PathRecord(cid, _FIGURES.decode(figures), _ACCEPTED.decode(accepted), terminal.get(cid, {}))
            for cid, figures, accepted in db.execute(
                "SELECT command_id, figures, accepted FROM paths ORDER BY seq"
            )
        ]
        pose = _POSE.decode(meta["pose"]) if "pose" in meta else Pose()
        return Recovered(int(meta.get("issued", "0")), pose, paths)

    def record(
        self, events: list[MotionEvent], paths: dict[str, PathRecord], issued: int, pose: Pose
    ) -> None:
        """One batch in one transaction: the paths just accepted, the terminal events, the id
        sequence and the global pose (`paths`: the records of the `accepted` events' ids)."""
        db = self._db
        with _transaction(db):
            for event in events:
                if event.kind == "accepted" and (path := paths.get(event.command_id)) is not None:
                    row = db.execute(
                        "INSERT OR IGNORE INTO paths (command_id, figures, accepted) VALUES (?, ?, ?)",
                        (
                            path.command_id,
                            msgspec.json.encode(path.figures),
                            msgspec.json.encode(path.accepted),
                        ),
                    ).lastrowid
                    if row is not None and row % PRUNE_EVERY == 0:
                        self._prune()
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
        self.db.execute("ROLLBACK" if kind is not None else "COMMIT")
