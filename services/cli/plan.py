"""`lejon plan FIGURE`: the steering parameters of one figure (the 2006 report's tables 1.3–1.5)."""

from __future__ import annotations

import argparse
import json
from typing import Any

import msgspec

from lejon_bus.figures import ORIGIN, plan
from lejon_bus.navigation import Leg, legs_of
from lejon_bus.profile import load_profile
from schemas.figures import Goto
from schemas.profile import DriveParameters
from services.cli.common import ExitCode, Subparsers, add_figure_arguments, figure_from_args


def register(sub: Subparsers) -> None:
    p = sub.add_parser("plan", help="steering parameters of one figure (the 2006 report's tables 1.3-1.5)")
    add_figure_arguments(p)
    p.add_argument("--profile", default="didi", metavar="NAME|PATH")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_plan)


def _plan(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile)
    figure = figure_from_args(args)
    legs = legs_of(figure, ORIGIN, "figure")
    if not isinstance(figure, Goto):
        out = _planned(legs[0], profile)
    else:  # planned from TRANSLATE/ROTATE/CURVE, from the origin of the path's frame
        out = {
            "legs": [{"figure": msgspec.to_builtins(one.figure), **_planned(one, profile)} for one in legs]
        }
    if args.json:
        print(json.dumps(out, indent=2))
        return ExitCode.DONE
    for part in out.get("legs", [out]):
        for key, value in part.items():
            print(f"{key:15} {value}")
    return ExitCode.DONE


def _planned(one: Leg, profile: DriveParameters) -> dict[str, Any]:
    params = plan(one.figure, profile, "figure")
    return {
        "target_ticks": msgspec.to_builtins(params.target_ticks),
        "direction": msgspec.to_builtins(params.direction),
        "power": msgspec.to_builtins(params.power),
        "drift_setpoint": params.drift_setpoint,
        "target_pose": msgspec.to_builtins(one.end),
    }
