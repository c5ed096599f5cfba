"""`lejon profile`, `lejon plan`, `lejon schema export`: look at the maths without a robot."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

import msgspec

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import ORIGIN, plan
from lejon_bus.kinematics import Constants
from lejon_bus.navigation import Leg, legs_of
from lejon_bus.profile import load_profile
from lejon_bus.ranges import Ranges
from schemas import export
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.profile import DriveParameters


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("profile", help="show a robot profile and its derived constants")
    p.add_argument("profile", metavar="NAME|PATH")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_profile)

    p = sub.add_parser("plan", help="steering parameters of one figure (seed tables 1.3-1.5)")
    add_figure_arguments(p)
    p.add_argument("--profile", default="didi", metavar="NAME|PATH")
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_plan)

    p = sub.add_parser("schema", help="JSON Schema of the wire messages")
    p.add_argument("action", choices=["export"])
    p.add_argument("--dir", type=Path, default=export.JSON_DIR)
    p.set_defaults(func=_schema)


def add_figure_arguments(p: argparse.ArgumentParser) -> None:
    """`translate DIST | rotate ANGLE | curve RADIUS ANGLE | goto X Y [THETA] [--power P]`, shared by
    several commands."""
    p.add_argument("figure", choices=["translate", "rotate", "curve", "goto"])
    p.add_argument("values", nargs="+", type=float, metavar="VALUE")
    p.add_argument("--power", type=int, default=None, metavar="P")


def figure_from_args(args: argparse.Namespace) -> Figure:
    """Build a figure from the command line; a wrong count or value names the field."""
    need = {
        "translate": ["distance_cm"],
        "rotate": ["angle_deg"],
        "curve": ["radius_cm", "angle_deg"],
        "goto": ["x_cm", "y_cm", "theta_deg"],
    }[args.figure]
    optional = 1 if args.figure == "goto" else 0
    if not len(need) - optional <= len(args.values) <= len(need):
        count = f"{len(need) - optional} or {len(need)}" if optional else f"{len(need)}"
        raise InvalidInput(args.figure, f"takes {count} value(s): {' '.join(need)}")
    values = dict(zip(need, args.values, strict=False))
    kinds: dict[str, type[Figure]] = {"translate": Translate, "rotate": Rotate, "curve": Curve, "goto": Goto}
    kind = kinds[args.figure]
    try:
        return msgspec.convert({**values, "power": args.power}, kind)
    except msgspec.ValidationError as error:
        raise InvalidInput.from_msgspec(error) from error


def pose_dict(pose: Any) -> dict[str, float]:
    return {"x_cm": pose.x_cm, "y_cm": pose.y_cm, "theta_deg": pose.theta_deg}


def _profile(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile)
    data = msgspec.to_builtins(profile)
    data["derived"] = Constants.of(profile).derived()
    data["ranges"] = Ranges.of(profile).rules()
    if args.json:
        print(json.dumps(data, indent=2))
        return 0
    derived, ranges = data.pop("derived"), data.pop("ranges")
    print(f"profile {profile.name} ({profile.drive.upper()})")
    for key, value in data.items():
        if key != "name":
            print(f"  {key:26} {value}")
    print("derived (seed 1.2.5-1.2.10)")
    for key, value in derived.items():
        print(f"  {key:26} {value:.6g}")
    print("ranges (lejon_bus.ranges)")
    for key, value in ranges.items():
        print(f"  {key:26} {value}")
    return 0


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
        return 0
    for part in out.get("legs", [out]):
        for key, value in part.items():
            print(f"{key:15} {value}")
    return 0


def _planned(one: Leg, profile: DriveParameters) -> dict[str, Any]:
    params = plan(one.figure, profile, "figure")
    return {
        "target_ticks": msgspec.to_builtins(params.target_ticks),
        "direction": msgspec.to_builtins(params.direction),
        "power": msgspec.to_builtins(params.power),
        "drift_setpoint": params.drift_setpoint,
        "target_pose": pose_dict(one.end),
    }


def _schema(args: argparse.Namespace) -> int:
    for path in export.export(args.dir):
        print(path)
    return 0
