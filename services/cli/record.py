"""`lejon record`: every key of a robot (or a fleet) into an MCAP file, until Ctrl-C, SIGTERM,
`--duration` or `--max-bytes`; the file is finished (its summary written) on every one of them."""

from __future__ import annotations

import argparse
import asyncio
import signal
import sys
import threading
from pathlib import Path

import zenoh

from lejon_bus.bridge import Bus
from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from services.cli.common import ExitCode, Subparsers, add_bus_arguments, bus_options
from services.daemon import parse_robots


def register(sub: Subparsers) -> None:
    p = sub.add_parser("record", help="record every key of a robot or a fleet into an MCAP file")
    who = p.add_mutually_exclusive_group()
    who.add_argument("--robot", default=None, metavar="ID", help="robot id (default didi)")
    who.add_argument("--robots", default=None, metavar="LIST", help="comma-separated robot ids (a fleet)")
    p.add_argument("--out", type=Path, required=True, metavar="FILE.mcap")
    p.add_argument("--duration", type=float, default=None, metavar="S", help="stop after S seconds")
    p.add_argument(
        "--max-bytes", type=int, default=None, metavar="N", help="stop before the file passes N bytes"
    )
    p.add_argument(
        "--profile",
        default="didi",
        metavar="NAME|PATH",
        help="the robots' profile, attached to the file (the daemon does not publish it; default didi)",
    )
    p.add_argument(
        "--no-foxglove",
        action="store_true",
        help="only the bus messages: no Foxglove poses, frames and tracks beside them",
    )
    add_bus_arguments(p, "client")
    p.set_defaults(func=_record)


def _record(args: argparse.Namespace) -> int:
    from services.recording.recorder import Recorder
    from services.recording.writer import RecordingWriter

    robots = parse_robots(args.robots) if args.robots else parse_robots(args.robot or "didi")
    if args.duration is not None and not args.duration > 0:
        raise InvalidInput("duration", f"must be a positive number of seconds, got {args.duration}")
    profile = load_profile(args.profile)
    if args.out.parent and not args.out.parent.exists():
        raise InvalidInput("out", f"the directory {args.out.parent} does not exist")
    writer = RecordingWriter(
        args.out, args.max_bytes, foxglove=not args.no_foxglove
    )  # refuses a too small --max-bytes before joining

    async def main() -> str:
        stop = asyncio.Event()
        if threading.current_thread() is threading.main_thread():
            loop = asyncio.get_running_loop()
            loop.add_signal_handler(signal.SIGTERM, stop.set)
            loop.add_signal_handler(signal.SIGINT, stop.set)
        async with Bus(bus_options(args, "client")) as bus:
            async with Recorder(bus, robots, writer, profile=profile) as recorder:
                print(
                    f"lejon record: recording {', '.join(robots)} into {args.out}",
                    file=sys.stderr,
                    flush=True,
                )
                why = await recorder.run(args.duration, stop)
            seconds = max(1e-9, (recorder.stopped_ns - recorder.started_ns) / 1e9)
            counts = writer.counts
            print(
                f"lejon record: {counts.messages} messages on {len(counts.per_key)} keys in {seconds:.1f} s "
                f"({counts.messages / seconds:.0f}/s), {recorder.dropped} dropped, stopped by {why}; "
                f"{args.out.stat().st_size} bytes",
                file=sys.stderr,
            )
            return why

    try:
        asyncio.run(main())
    except zenoh.ZError as error:
        print(f"lejon: record: {error} (is `lejon run` running? see --connect)", file=sys.stderr)
        writer.finish()
        return ExitCode.NO_DAEMON
    return ExitCode.DONE
