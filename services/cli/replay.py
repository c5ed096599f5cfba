"""`lejon replay FILE`: a recording's bus messages published back at their recorded pace (or
`--speed` N× it), under their own robot's name or `--robot`'s, from the start to `--until`
recorded seconds, the keys matching `--keys`."""

from __future__ import annotations

import argparse
import asyncio
import sys
from pathlib import Path

import zenoh

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from services.cli.common import ExitCode, Subparsers, add_bus_arguments, bus_options


def register(sub: Subparsers) -> None:
    p = sub.add_parser("replay", help="publish a recording back onto the bus at its recorded pace")
    p.add_argument("file", type=Path, metavar="FILE.mcap")
    p.add_argument(
        "--robot", default=None, metavar="ID", help="publish under this robot's name (a one-robot recording)"
    )
    p.add_argument(
        "--speed", type=float, default=1.0, metavar="N", help="N times the recorded pace (default 1)"
    )
    p.add_argument(
        "--until", type=float, default=None, metavar="S", help="stop S recorded seconds after the start"
    )
    p.add_argument(
        "--keys",
        default=None,
        metavar="GLOB",
        help="only keys matching GLOB, e.g. 'rcx/*' or 'lejon/*/drive/**'",
    )
    add_bus_arguments(p, "daemon")
    p.set_defaults(func=_replay)


def _replay(args: argparse.Namespace) -> int:
    from services.recording.read import read_recording
    from services.recording.replay import replay, schedule

    if args.robot is not None:
        Keys(args.robot)  # refuses an id that is not one key chunk
    recording = read_recording(args.file)
    plan = schedule(recording, args.robot, args.speed, args.until, args.keys)
    span = plan[-1].at_s if plan else 0.0

    async def main() -> int:
        async with Bus(bus_options(args, "daemon")) as bus:
            print(
                f"lejon replay: {len(plan)} messages of {', '.join(recording.robots()) or 'no robot'} "
                f"over {span:.1f} s{'' if recording.complete else ' (the file was cut short)'}",
                file=sys.stderr,
                flush=True,
            )
            return await replay(bus, plan)

    try:
        count = asyncio.run(main())
    except zenoh.ZError as error:
        print(f"lejon: replay: {error} (see --listen, --connect)", file=sys.stderr)
        return ExitCode.NO_DAEMON
    print(f"lejon replay: {count} messages published", file=sys.stderr)
    return ExitCode.DONE
