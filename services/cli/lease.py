"""`lejon lease acquire|take|return|status`: the exclusive right to submit and control a robot.

Without `--hold` the lease lives for `--ttl` seconds (a script renews it with `acquire` again);
with `--hold` the command keeps it alive until Ctrl-C, says when a supervisor takes it, and returns
it on the way out. Exit 6 when another client holds it (who and until when on stderr).
"""

from __future__ import annotations

import argparse
import asyncio
import json
from typing import Any, get_args

import msgspec

from lejon_bus.client import LejonClient
from schemas.clients import Lease, OnLapse
from services.cli.common import ExitCode, Subparsers, client_command


def register(sub: Subparsers) -> None:
    p = sub.add_parser("lease", help="acquire, take, return or show the robot's lease")
    actions = p.add_subparsers(dest="action", required=True, metavar="ACTION")
    for name, help in (
        ("acquire", "take the lease when nobody holds it (or renew yours)"),
        ("take", "take the lease from its holder (supervisor), who is told"),
    ):
        q = client_command(actions, name, help, _acquire)
        q.add_argument(
            "--ttl", type=float, default=10.0, metavar="S", help="lapses S s after the last keep-alive"
        )
        q.add_argument(
            "--on-lapse",
            choices=get_args(OnLapse),
            default="stop",
            help="when it lapses the running figure stops now (default) or finishes; queued paths "
            "are cancelled",
        )
        q.add_argument("--hold", action="store_true", help="keep it alive until Ctrl-C, then return it")
    client_command(actions, "return", "give the lease back (your paths go on)", _return)
    q = client_command(actions, "status", "who holds the lease and until when", _status)
    q.add_argument("--json", action="store_true")


def lease_text(lease: Lease | None) -> str:
    if lease is None:
        return "lease    nobody holds it (anyone may queue)"
    return (
        f"lease    held by {lease.holder or 'an anonymous client'} until {lease.until} "
        f"({lease.expires_in_s:.1f} s more; on lapse: {lease.on_lapse})"
    )


async def _acquire(client: LejonClient, args: argparse.Namespace) -> int:
    take = args.action == "take"
    get = client.take_lease if take else client.acquire_lease
    if not args.hold:
        print(lease_text(await get(args.ttl, args.on_lapse)), flush=True)
        return ExitCode.DONE
    events = client.lease_events()
    lease = await get(args.ttl, args.on_lapse)
    print(lease_text(lease) + "; kept alive until Ctrl-C", flush=True)
    keeper = asyncio.create_task(_keep(client, args.ttl))
    try:
        async for event in events:
            if event.kind in ("taken", "lapsed") and event.holder == client.client:
                print(f"lease    {event.kind}: {event.reason}", flush=True)
                return ExitCode.FAILED
    finally:
        keeper.cancel()
        held = await client.lease_status()
        if held is not None and held.holder == client.client:
            await client.return_lease()
            print("lease    returned", flush=True)
    return ExitCode.DONE


async def _keep(client: LejonClient, ttl_s: float) -> None:
    while True:
        await asyncio.sleep(ttl_s / 3)
        await client.keep_lease()


async def _return(client: LejonClient, args: argparse.Namespace) -> int:
    await client.return_lease()
    print("lease    returned", flush=True)
    return ExitCode.DONE


async def _status(client: LejonClient, args: argparse.Namespace) -> int:
    lease = await client.lease_status()
    if args.json:
        data: Any = msgspec.to_builtins(lease)
        print(json.dumps(data))
    else:
        print(lease_text(lease))
    return ExitCode.DONE
