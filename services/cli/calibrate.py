"""`lejon calibrate`: the simulator against the 2006 report's tables 4.1–4.5, as markdown."""

from __future__ import annotations

import argparse
from pathlib import Path

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from services.calibration.calibrate import calibrate, markdown
from services.cli.common import ExitCode, Subparsers
from services.evaluation import headline


def register(sub: Subparsers) -> None:
    p = sub.add_parser("calibrate", help="the simulator against the 2006 report's tables 4.1-4.5 (markdown)")
    p.add_argument("--profile", default="didi", metavar="NAME|PATH")
    p.add_argument("--seeds", type=int, default=30, help="robots (seeds K..K+N-1) per table cell")
    p.add_argument(
        "--first-seed",
        type=int,
        default=0,
        metavar="K",
        help="the first robot's seed (default 0; another K: robots held out from a fit's)",
    )
    p.add_argument(
        "--readme",
        type=Path,
        default=None,
        metavar="FILE",
        help="write table 4.5's M under the profiles didi and didi2006 into FILE's block "
        "<!-- headline: curves --> (instead of the tables of --profile)",
    )
    p.set_defaults(func=_calibrate)


def _calibrate(args: argparse.Namespace) -> int:
    if args.seeds < 1:
        raise InvalidInput("seeds", f"must be at least 1, got {args.seeds}")
    profile = load_profile(args.profile)
    command = "lejon calibrate" if args.profile == "didi" else f"lejon calibrate --profile {args.profile}"
    if args.first_seed < 0:
        raise InvalidInput("first_seed", f"must be at least 0, got {args.first_seed}")
    if args.seeds != 30:
        command += f" --seeds {args.seeds}"
    if args.first_seed:
        command += f" --first-seed {args.first_seed}"
    if args.readme is not None:
        if args.profile != "didi":
            raise InvalidInput("profile", "--readme compares didi and didi2006: give no --profile")
        seeds, first = args.seeds, args.first_seed
        runs = [(name, calibrate(load_profile(name), seeds, first)) for name in headline.CURVE_PROFILES]
        changed = headline.write(args.readme, "curves", headline.curves(runs))
        print(f"lejon calibrate: {args.readme}: table 4.5 {'written' if changed else 'unchanged'}")
        return ExitCode.DONE
    print(markdown(calibrate(profile, args.seeds, args.first_seed), command), end="")
    return ExitCode.DONE
