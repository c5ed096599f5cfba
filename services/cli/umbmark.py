"""`lejon umbmark`: Borenstein & Feng's bidirectional square through the running daemon.

The procedure is `services.calibration.umbmark.procedure`, the estimate (`--method exact`: the
exact fit of every run, or the paper's formulas) `core`, the printed report, JSON and plot
`report`. `--measure ask`: a person types each end position (and the turns' headings) in; `--out`
writes the profile with the corrected wheel diameters and axle.
"""

from __future__ import annotations

import argparse
import asyncio
import json
import math
import sys
from pathlib import Path

from lejon_bus.client import ClientError, LejonClient
from lejon_bus.errors import InvalidInput
from lejon_bus.profile import parse_profile, profile_text
from services.calibration.profile_patch import patch_profile
from services.calibration.umbmark.core import (
    METHODS,
    Direction,
    Point,
    Umbmark,
    corrected_geometry,
)
from services.calibration.umbmark.procedure import (
    ASK_RUNS,
    ASK_TURNS,
    LAPS,
    RUNS,
    TURNS,
    UmbmarkFailed,
    run_umbmark,
)
from services.calibration.umbmark.report import as_json, from_json, plot, report
from services.cli.common import (
    ExitCode,
    Subparsers,
    add_bus_arguments,
    bus_options,
    client_exit,
)


def register(sub: Subparsers) -> None:
    p = sub.add_parser(
        "umbmark", help="UMBmark: E_d and E_b from a bidirectional square (through the daemon)"
    )
    p.add_argument("--robot", default="didi", metavar="ID", help="robot id (default didi)")
    p.add_argument(
        "--profile", default=None, metavar="NAME|PATH", help="the daemon's profile (default: the robot id)"
    )
    p.add_argument("--side", type=float, default=100.0, metavar="CM", help="side of the square (default 100)")
    p.add_argument(
        "--runs",
        type=int,
        default=None,
        metavar="N",
        help=f"runs in each direction (default {RUNS} with --measure truth: what 10× on the simulated"
        f" NXT needs; {ASK_RUNS} with --measure ask, as UMBmark does)",
    )
    p.add_argument(
        "--turns",
        type=int,
        default=None,
        metavar="N",
        help=f"turn runs in each direction, for E_b (default {TURNS} with --measure truth, {ASK_TURNS} with"
        " --measure ask: a person gives each heading; 0: squares only)",
    )
    p.add_argument(
        "--laps", type=int, default=LAPS, metavar="K", help=f"whole rotations per turn run (default {LAPS})"
    )
    p.add_argument(
        "--power", type=int, default=None, metavar="P", help="power level (default: the profile's)"
    )
    p.add_argument("--measure", choices=("truth", "ask"), default="truth", help="the true end position")
    p.add_argument(
        "--method",
        choices=METHODS,
        default="exact",
        help="the estimate: the exact fit of every run (default) or the paper's closed-form formulas",
    )
    p.add_argument(
        "--out", type=Path, default=None, metavar="PROFILE.toml", help="write the corrected profile"
    )
    p.add_argument("--json", type=Path, default=None, metavar="FILE", help="write the return errors as JSON")
    p.add_argument("--plot", type=Path, default=None, metavar="FILE.png", help="plot the return positions")
    p.add_argument(
        "--compare",
        type=Path,
        default=None,
        metavar="FILE",
        help="an earlier run's --json, drawn in the plot",
    )
    p.add_argument(
        "--timeout", type=float, default=600.0, metavar="S", help="limit for one run (default 600)"
    )
    add_bus_arguments(p, "client")
    p.set_defaults(func=_umbmark)


async def _ask_user(direction: Direction, k: int) -> Point:
    """The measured end position of a real robot, typed in (cm, relative to the start mark)."""
    while True:
        text = await asyncio.to_thread(
            input, f"{direction} run {k + 1}: end position x y in cm from the start mark (x ahead, y left): "
        )
        try:
            x, y = (float(v) for v in text.replace(",", " ").split())
        except ValueError:
            print("  two numbers, e.g. `3.5 -1.2`", file=sys.stderr)
            continue
        if math.isfinite(x) and math.isfinite(y):
            input_ = "put the robot back on the start mark, facing +x, and press Enter: "
            await asyncio.to_thread(input, input_)
            return x, y


async def _ask_mark(direction: Direction) -> None:
    await asyncio.to_thread(
        input,
        f"{direction} turns: mark the robot's heading now (e.g. a line along its side) and press Enter: ",
    )


async def _ask_heading(direction: Direction, k: int) -> float:
    """A turn run's end heading, typed in: degrees from the mark, counter-clockwise positive."""
    while True:
        text = await asyncio.to_thread(
            input, f"{direction} turn {k + 1}: heading in degrees from the mark (counter-clockwise +): "
        )
        try:
            value = float(text)
        except ValueError:
            print("  one number, e.g. `-2.5`", file=sys.stderr)
            continue
        if math.isfinite(value):
            return value


def _umbmark(args: argparse.Namespace) -> int:
    if not (math.isfinite(args.side) and args.side > 0):
        raise InvalidInput("side", f"must be a positive number of cm, got {args.side}")
    if args.runs is None:
        args.runs = RUNS if args.measure == "truth" else ASK_RUNS
    if args.runs < 1:
        raise InvalidInput("runs", f"must be at least 1, got {args.runs}")
    if args.turns is None:
        args.turns = TURNS if args.measure == "truth" else ASK_TURNS
    if args.turns < 0:
        raise InvalidInput("turns", f"must be 0 or more, got {args.turns}")
    if args.laps < 1:
        raise InvalidInput("laps", f"must be at least 1, got {args.laps}")
    text, source = profile_text(args.profile or args.robot)
    profile = parse_profile(text, source)
    compare = from_json(args.compare) if args.compare is not None else None
    axle = profile.axle_effective_cm or profile.axle_cm
    ask = _ask_user if args.measure == "ask" else None

    def on_run(direction: Direction, k: int, e: Point) -> None:
        print(f"{direction} run {k + 1}: ε = ({e[0]:.2f}, {e[1]:.2f}) cm", file=sys.stderr, flush=True)

    def on_turn(direction: Direction, k: int, e: float) -> None:
        print(f"{direction} turn {k + 1}: ε θ = {e:.2f}°", file=sys.stderr, flush=True)

    async def main() -> Umbmark:
        async with LejonClient(args.robot, bus_options(args, "client")) as client:
            return await run_umbmark(
                client,
                args.side,
                args.runs,
                axle,
                power=args.power,
                ask=ask,
                turns=args.turns,
                laps=args.laps,
                ask_mark=_ask_mark,
                ask_heading=_ask_heading,
                timeout=args.timeout,
                on_run=on_run,
                on_turn=on_turn,
            )

    try:
        result = asyncio.run(main())
    except ClientError as error:
        return client_exit(error)
    except (UmbmarkFailed, TimeoutError) as error:
        print(f"lejon: umbmark: {error or 'a run timed out'}", file=sys.stderr)
        return ExitCode.FAILED
    print(
        f"`lejon umbmark --side {args.side:g} --runs {args.runs} --turns {args.turns} --laps {args.laps}`"
        f" on robot {args.robot} ({source})"
    )
    print()
    print("\n".join(report(result, profile, args.method)))
    if args.json is not None:
        args.json.write_text(json.dumps(as_json(result, args.method), indent=2) + "\n", encoding="utf-8")
    if args.plot is not None:
        print(f"plot: {plot(result, args.plot, compare)}")
    if args.out is not None:
        patched = patch_profile(text, None, corrected_geometry(profile, result, args.method), str(args.out))
        try:
            args.out.write_text(patched, encoding="utf-8")
        except OSError as error:
            raise InvalidInput("out", f"cannot be written ({error.strerror})") from error
        print(f"wrote {args.out}")
    return ExitCode.DONE
