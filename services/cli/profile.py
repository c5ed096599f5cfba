"""`lejon profile NAME|PATH`: a robot profile and its derived constants, without a robot."""

from __future__ import annotations

import argparse
import json

import msgspec

from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from lejon_bus.ranges import Ranges
from services.cli.common import ExitCode, Subparsers


def register(sub: Subparsers) -> None:
    p = sub.add_parser("profile", help="show a robot profile and its derived constants")
    p.add_argument("profile", metavar="NAME|PATH")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_profile)


def _profile(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile)
    data = msgspec.to_builtins(profile)
    data["derived"] = Constants.of(profile).derived()
    data["ranges"] = Ranges.of(profile).rules()
    if args.json:
        print(json.dumps(data, indent=2))
        return ExitCode.DONE
    derived, ranges = data.pop("derived"), data.pop("ranges")
    print(f"profile {profile.name} ({profile.drive.upper()})")
    for key, value in data.items():
        if key != "name":
            print(f"  {key:26} {value}")
    print("derived (the 2006 report's 1.2.5-1.2.10)")
    for key, value in derived.items():
        print(f"  {key:26} {value:.6g}")
    print("ranges (lejon_bus.ranges)")
    for key, value in ranges.items():
        print(f"  {key:26} {value}")
    return ExitCode.DONE
