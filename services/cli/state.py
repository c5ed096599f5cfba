"""`lejon state`: the drive-model's state, current figure, queue and pose."""

from __future__ import annotations

import argparse
import json

import msgspec

from lejon_bus.client import LejonClient
from schemas.drive import STATE_PAGE
from services.cli.common import ExitCode, Subparsers, client_command
from services.cli.formatting import state_text


def register(sub: Subparsers) -> None:
    p = client_command(sub, "state", "the drive-model's state, current figure, queue and pose", _state)
    p.add_argument("--json", action="store_true")
    p.add_argument("--offset", type=int, default=0, metavar="N", help="list the queue from path N")
    p.add_argument(
        "--limit",
        type=int,
        default=STATE_PAGE,
        metavar="N",
        help=f"list N queued paths (default {STATE_PAGE})",
    )


async def _state(client: LejonClient, args: argparse.Namespace) -> int:
    state = await client.state(args.offset, args.limit)
    print(json.dumps(msgspec.to_builtins(state)) if args.json else state_text(state))
    return ExitCode.DONE
