"""`lejon status ID`: where one path is: queued, running, ended (with its outcome), unknown."""

from __future__ import annotations

import argparse
import json

import msgspec

from lejon_bus.client import LejonClient
from services.cli.common import ExitCode, Subparsers, client_command
from services.cli.formatting import event_line


def register(sub: Subparsers) -> None:
    p = client_command(
        sub, "status", "where one path is: queued, running, ended (with its outcome), unknown", _status
    )
    p.add_argument("id", metavar="ID")
    p.add_argument("--json", action="store_true")


async def _status(client: LejonClient, args: argparse.Namespace) -> int:
    """Exit 0 for a path that is queued, running or ended with every figure finished; 1 otherwise."""
    status = await client.status(args.id)
    if args.json:
        print(json.dumps(msgspec.to_builtins(status)))
    else:
        where = f", queue position {status.queue_position}" if status.queue_position is not None else ""
        count = (
            f": {len(status.terminal)} of {status.figure_count} figures ended" if status.figure_count else ""
        )
        print(f"{status.command_id} {status.status}{count}{where}")
        for event in status.terminal:
            print(event_line(event, False))
    if status.status == "unknown" or any(e.kind != "finished" for e in status.terminal):
        return ExitCode.FAILED
    return ExitCode.DONE
