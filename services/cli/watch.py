"""`lejon watch`: one line per report and event, until Ctrl-C (or `--count` lines)."""

from __future__ import annotations

import argparse

from lejon_bus.client import LejonClient
from services.cli.common import ExitCode, Subparsers, client_command
from services.cli.formatting import event_line


def register(sub: Subparsers) -> None:
    p = client_command(sub, "watch", "one line per report and event, until Ctrl-C", _watch)
    p.add_argument("--events", action="store_true", help="only the events, no reports")
    p.add_argument("--json", action="store_true", help="JSON lines")
    p.add_argument("--count", type=int, default=None, metavar="N", help="stop after N lines")


async def _watch(client: LejonClient, args: argparse.Namespace) -> int:
    printed = 0
    async with client.event_feed() if args.events else client.activity() as stream:  # the feed catches up
        async for message in stream:
            print(event_line(message, args.json), flush=True)
            printed += 1
            if printed == args.count:
                break
    return ExitCode.DONE
