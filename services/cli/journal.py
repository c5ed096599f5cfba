"""`lejon journal check|repair`: is the drive-model's journal fit to start from, and if not, a
fresh one with what of it still reads (`services.drive_model.journal.repair`).

`check` exits 0 when `lejon run` would start from it, 5 (`ExitCode.JOURNAL`) otherwise (the one sentence
`lejon run` says, naming the file and the way out). `repair` moves a damaged file aside and
keeps every row that reads and decodes; a journal that is fine is left alone. The daemon exits
5 too, before any service starts; the systemd units do not restart on it.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from services.cli.common import ExitCode, Subparsers
from services.drive_model.journal import JournalError, check, default_state_dir, journal_path, repair


def register(sub: Subparsers) -> None:
    p = sub.add_parser("journal", help="check or repair the drive-model's journal")
    p.add_argument("action", choices=["check", "repair"])
    p.add_argument("--robot", default="didi", metavar="ID")
    p.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"where the journal lives (default {default_state_dir()}, or $LEJON_STATE_DIR)",
    )
    p.set_defaults(func=_journal)


def _journal(args: argparse.Namespace) -> int:
    path = journal_path(args.state_dir or default_state_dir(), args.robot)
    try:
        recovered = check(path)
    except JournalError as error:
        if args.action == "check":
            print(f"lejon: {error}", file=sys.stderr)
            return ExitCode.JOURNAL
        return _repair(path, error)
    ended = sum(1 for p in recovered.paths if p.ended)
    print(
        f"journal {path}: fine, {len(recovered.paths)} paths ({ended} ended), next id after "
        f"{recovered.issued}" + ("; nothing to repair" if args.action == "repair" else "")
    )
    return ExitCode.DONE


def _repair(path: Path, found: JournalError) -> int:
    try:
        done = repair(path, time.strftime("%Y%m%dT%H%M%SZ", time.gmtime()))
    except JournalError as error:
        print(f"lejon: cannot repair: {error}", file=sys.stderr)
        return ExitCode.JOURNAL
    left = f", {done.unreadable} unreadable rows left behind" if done.unreadable else ""
    print(
        f"journal {path}: it {found.problem}; moved aside to {done.aside}; the fresh journal keeps "
        f"{done.paths} paths and {done.terminal} terminal events{left}, next id after {done.issued}"
    )
    return ExitCode.DONE
