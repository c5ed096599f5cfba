"""`lejon cancel ID | --all`: cancel one path (running or queued), or every path."""

from __future__ import annotations

import argparse

from lejon_bus.client import LejonClient
from services.cli.common import ExitCode, Subparsers, client_command


def register(sub: Subparsers) -> None:
    p = client_command(
        sub, "cancel", "cancel one path (running or queued) or, with --all, every path", _cancel
    )
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("id", nargs="?", default=None, metavar="ID")
    which.add_argument("--all", action="store_true", help="cancel the running path and clear the queue")


async def _cancel(client: LejonClient, args: argparse.Namespace) -> int:
    done = await (client.cancel(all=True) if args.all else client.cancel(args.id))
    print(f"cancelled {', '.join(done.affected) or 'nothing'}, state {done.state}")
    return ExitCode.DONE
