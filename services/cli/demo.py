"""`lejon demo`: the README's main command (the embedded daemon drives the 2006 report's 4.3 test course)."""

from __future__ import annotations

import argparse
import asyncio
import logging
import sys
from pathlib import Path
from typing import get_args

from lejon_bus.profile import load_profile
from schemas.profile import ControllerName
from services.cli.common import ExitCode, Subparsers
from services.cli.formatting import event_line
from services.evaluation import headline
from services.harness import demo
from services.harness.course import COURSE


def register(sub: Subparsers) -> None:
    p = sub.add_parser("demo", help="drive the closed test course on the simulated robot, print and plot it")
    p.add_argument("--lockstep", action="store_true", help="simulate as fast as possible (default: realtime)")
    p.add_argument("--out", type=Path, default=Path("lejon-demo.png"), metavar="FILE.png", help="the plot")
    p.add_argument("--robot", default="didi", metavar="ID")
    p.add_argument("--profile", default="didi", metavar="NAME|PATH")
    p.add_argument("--seed", type=int, default=0, metavar="S", help="the simulated robot's random seed")
    p.add_argument(
        "--controller", choices=get_args(ControllerName), default=None, help="default: the profile's"
    )
    p.add_argument("--json", action="store_true", help="events as JSON lines")
    p.add_argument(
        "--readme",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the course's closure under lejon and lejon2006 (as --lockstep drives it) into FILE's "
        "block <!-- headline: demo -->, and drive nothing",
    )
    p.set_defaults(func=_demo)


def _demo(args: argparse.Namespace) -> int:
    if args.readme is not None:
        profile = load_profile(args.profile)
        ends = headline.demo_ends(profile, COURSE, args.seed)
        table = headline.demo(ends, Path(args.profile).stem, args.seed)
        changed = headline.write(args.readme, "demo", table)
        print(f"lejon demo: {args.readme}: the demo's closure {'written' if changed else 'unchanged'}")
        return 0
    logging.basicConfig(level=logging.WARNING, format="%(name)s: %(message)s", stream=sys.stderr)
    mode = "lockstep" if args.lockstep else "realtime"
    print(f"lejon demo: robot {args.robot} ({args.profile}, {mode}, seed {args.seed}), "
          f"{len(COURSE)} figures of the 2006 report's 4.3 test course")  # fmt: skip
    try:
        run = asyncio.run(
            demo.run_demo(
                robot=args.robot,
                profile=args.profile,
                lockstep=args.lockstep,
                seed=args.seed,
                controller=args.controller,
                on_event=lambda event: print(event_line(event, args.json), flush=True),
            )
        )
    except demo.DemoFailed as error:
        print(f"lejon demo: {error}", file=sys.stderr)
        return ExitCode.FAILED
    print()
    print(demo.table(run.rows))
    print(demo.closure(run.rows))
    print(f"plot: {demo.plot(run, COURSE, args.out)}")
    return ExitCode.DONE if run.rows and all(row.end == "finished" for row in run.rows) else ExitCode.FAILED
