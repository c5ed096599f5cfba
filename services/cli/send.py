"""`lejon send`: queue one figure; with `--wait`, print its events until it ends."""

from __future__ import annotations

import argparse
import json

import msgspec

from lejon_bus.client import LejonClient, PathHandle
from services.cli.common import ExitCode, Subparsers, add_figure_arguments, client_command, figure_from_args
from services.cli.formatting import event_line


def register(sub: Subparsers) -> None:
    p = client_command(sub, "send", "queue one figure", submit)
    p.set_defaults(prepare=lambda args: [figure_from_args(args)])
    add_figure_arguments(p)
    add_submit_arguments(p)


def add_submit_arguments(p: argparse.ArgumentParser) -> None:
    """--id, --wait and --json of a command that queues a path (`send`, `path`)."""
    p.add_argument("--id", default=None, metavar="ID", help="client-chosen command id (a retry is safe)")
    p.add_argument(
        "--wait", action="store_true", help="wait for every figure's end; exit 0 only if all finished"
    )
    p.add_argument("--json", action="store_true", help="print the events as JSON lines")


async def submit(client: LejonClient, args: argparse.Namespace) -> int:
    """Queue `args.figures`; print the acceptance, or (`--wait`) every event until the path ends."""
    handle = await client.submit(args.figures, args.id)
    if not args.wait:
        accepted = handle.accepted
        if args.json:
            print(json.dumps({"kind": "accepted", **msgspec.to_builtins(accepted)}))
        else:
            n = accepted.figure_count
            print(
                f"accepted {accepted.command_id}: {n} figure{'s' * (n != 1)}, "
                f"queue position {accepted.queue_position}"
            )
        return ExitCode.DONE
    return await _wait(handle, args.json)


async def _wait(handle: PathHandle, as_json: bool) -> int:
    async for event in handle.stream():
        print(event_line(event, as_json), flush=True)
    ends = await handle.finished()
    return ExitCode.DONE if all(e.kind == "finished" for e in ends) else ExitCode.FAILED
