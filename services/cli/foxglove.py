"""`lejon foxglove`: a robot or a fleet live in Foxglove, over its WebSocket protocol (foxglove-sdk):
every bus key of the robots, and their poses, frames and tracks in the foxglove schemas."""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import threading

import zenoh

from lejon_bus.bridge import Bus
from services.cli.common import ExitCode, Subparsers, add_bus_arguments, bus_options
from services.daemon import parse_robots


def register(sub: Subparsers) -> None:
    p = sub.add_parser("foxglove", help="serve a robot or a fleet live to Foxglove (WebSocket)")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--robot", default=None, metavar="ID", help="robot id (default didi)")
    who.add_argument("--robots", default=None, metavar="LIST", help="comma-separated robot ids (a fleet)")
    p.add_argument("--host", default="127.0.0.1", help="address to serve on (default 127.0.0.1)")
    p.add_argument("--port", type=int, default=8765, help="port to serve on (default 8765, Foxglove's)")
    add_bus_arguments(p, "client")
    p.set_defaults(func=_foxglove)


def _foxglove(args: argparse.Namespace) -> int:
    from services.recording.live import Live

    robots = parse_robots(args.robots) if args.robots else parse_robots(args.robot or "didi")

    async def main() -> None:
        stop = asyncio.Event()
        if threading.current_thread() is threading.main_thread():
            loop = asyncio.get_running_loop()
            loop.add_signal_handler(signal.SIGTERM, stop.set)
            loop.add_signal_handler(signal.SIGINT, stop.set)
        async with Bus(bus_options(args, "client")) as bus, Live(bus, robots, args.host, args.port) as live:
            print(
                f"lejon foxglove: {', '.join(robots)} on ws://{args.host}:{live.port} "
                "(Foxglove: Open connection → Foxglove WebSocket)",
                file=sys.stderr,
                flush=True,
            )
            forwarding = asyncio.ensure_future(live.run())
            await stop.wait()
            forwarding.cancel()
            await asyncio.gather(forwarding, return_exceptions=True)
            print(f"lejon foxglove: {live.forwarded} messages forwarded", file=sys.stderr)

    try:
        asyncio.run(main())
    except zenoh.ZError as error:
        print(f"lejon: foxglove: {error} (is `lejon run` running? see --connect)", file=sys.stderr)
        return ExitCode.NO_DAEMON
    return ExitCode.DONE
