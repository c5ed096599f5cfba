"""`lejon simulate` and `lejon calibrate`: the steerer and the simulated RCX in process, no bus."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, get_args

import msgspec

from lejon_bus.errors import InvalidInput
from lejon_bus.navigation import Frame
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.figures import Figure, FigurePath
from schemas.profile import ControllerName, StopRule
from services import headline
from services.calibration import calibrate, markdown
from services.cli.inspect import add_figure_arguments, figure_from_args, pose_dict
from services.harness import FigureResult, SimulationResult, SimulationStuck, simulate


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("simulate", help="drive a figure or a path on the simulated robot (in process)")
    add_figure_arguments(p)
    for action in p._actions:  # the figure is optional here: --path may give the figures instead
        if action.dest == "figure":
            action.nargs, action.default = "?", None
        elif action.dest == "values":
            action.nargs, action.default = "*", []
    p.add_argument("--path", type=Path, default=None, metavar="FILE", help="JSON list of figures")
    p.add_argument("--profile", default="didi", metavar="NAME|PATH")
    p.add_argument("--controller", choices=get_args(ControllerName), default=None)
    p.add_argument(
        "--stop", choices=get_args(StopRule), default=None, help="stop rule (default: the profile's)"
    )
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--no-noise", action="store_true", help="the ideal robot: no mismatch, slip, play, loss")
    add_navigation_arguments(p)
    p.add_argument("--json", action="store_true")
    p.set_defaults(func=_simulate)

    p = sub.add_parser("calibrate", help="the simulator against the seed's tables 4.1-4.5 (markdown)")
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


def add_navigation_arguments(p: argparse.ArgumentParser) -> None:
    """--correct/--no-correct (MoveMentor, default: the profile's) and --frame (path or figure)."""
    p.add_argument(
        "--correct",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="MoveMentor's correction moves after each figure (default: the profile's, on)",
    )
    p.add_argument(
        "--frame",
        choices=get_args(Frame),
        default="path",
        help="path: each figure steered to its commanded pose in the path's frame (default); "
        "figure: relative to where the previous one ended (the seed's rule)",
    )


def _figures(args: argparse.Namespace) -> list[Figure]:
    if args.path is not None:
        if args.figure is not None:
            raise InvalidInput("path", "give either a figure or --path, not both")
        try:
            figures = msgspec.json.decode(args.path.read_bytes(), type=FigurePath)
        except OSError as error:
            raise InvalidInput("path", f"cannot be read ({error.strerror})") from error
        except msgspec.ValidationError as error:
            inner = InvalidInput.from_msgspec(error)
            sep = "" if inner.field.startswith("[") else "."
            raise InvalidInput(f"path{sep}{inner.field}", inner.rule) from error
        except msgspec.DecodeError as error:
            raise InvalidInput("path", f"is not valid JSON ({error})") from error
        if not figures:
            raise InvalidInput("path", "must hold at least one figure")
        return figures
    if args.figure is None:
        raise InvalidInput(
            "figure", "give translate DIST | rotate ANGLE | curve RADIUS ANGLE, or --path FILE"
        )
    return [figure_from_args(args)]


def _ticks(ticks: WheelPair) -> dict[str, int]:
    return {"left": ticks.left, "right": ticks.right}


def _block(r: FigureResult | SimulationResult) -> dict[str, Any]:
    return {
        "truth": pose_dict(r.truth),
        "odometry": pose_dict(r.odometry),
        "ticks": _ticks(r.ticks),
        "steps": r.steps,
        "sim_time_s": r.sim_time_s,
        **({"corrections": r.corrections} if isinstance(r, FigureResult) else {}),
    }


def result_dict(result: SimulationResult, path: bool) -> dict[str, Any]:
    """The JSON of `lejon simulate`: a single figure's local poses, or a path's global ones."""
    if not path:
        return _block(result.figures[0])
    return {**_block(result), "figures": [_block(f) for f in result.figures]}


def _simulate(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise InvalidInput("seed", f"must be a non-negative integer, got {args.seed}")
    profile = load_profile(args.profile)
    if args.stop is not None:
        profile = msgspec.structs.replace(profile, stop=args.stop)
    figures = _figures(args)
    try:
        result = simulate(
            profile,
            figures,
            controller=args.controller,
            seed=args.seed,
            noise=not args.no_noise,
            correct=args.correct,
            frame=args.frame,
        )
    except SimulationStuck as error:
        print(f"lejon: simulate: {error}", file=sys.stderr)
        return 1
    out = result_dict(result, args.path is not None)
    if args.json:
        print(json.dumps(out, indent=2))
        return 0
    for i, fig in enumerate(out.get("figures", [out])):
        if "figures" in out:
            print(f"figure {i}")
        for key in ("truth", "odometry"):
            pose = fig[key]
            print(
                f"  {key:9} x {pose['x_cm']:8.2f} cm  y {pose['y_cm']:8.2f} cm  θ {pose['theta_deg']:8.2f}°"
            )
        print(f"  ticks     left {fig['ticks']['left']}  right {fig['ticks']['right']}")
        print(f"  steps     {fig['steps']} ({fig['sim_time_s']:.1f} s)")
    if "figures" in out:
        print("path (global)")
        for key in ("truth", "odometry"):
            pose = out[key]
            print(
                f"  {key:9} x {pose['x_cm']:8.2f} cm  y {pose['y_cm']:8.2f} cm  θ {pose['theta_deg']:8.2f}°"
            )
    return 0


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
        return 0
    print(markdown(calibrate(profile, args.seeds, args.first_seed), command), end="")
    return 0
