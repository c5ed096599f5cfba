"""`lejon simulate`: drive a figure or a path on the simulated robot, in process (no bus)."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any, get_args

import msgspec

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.figures import Figure, FigurePath, Frame
from schemas.profile import ControllerName, StopRule
from services.cli.common import ExitCode, Subparsers, add_figure_arguments, figure_from_args
from services.harness.lockstep import FigureResult, SimulationResult, SimulationStuck, simulate


def register(sub: Subparsers) -> None:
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
        "figure: relative to where the previous one ended (the 2006 report's rule)",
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
        "truth": msgspec.to_builtins(r.truth),
        "odometry": msgspec.to_builtins(r.odometry),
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
        return ExitCode.FAILED
    out = result_dict(result, args.path is not None)
    if args.json:
        print(json.dumps(out, indent=2))
        return ExitCode.DONE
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
    return ExitCode.DONE
