"""`lejon eval`: the 2006 report's evaluation (4.2) on batches of simulated robots, in process, no bus."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import cast

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.profile import ControllerName, DriveParameters
from services.cli.common import ExitCode, Subparsers
from services.evaluation import headline
from services.evaluation import report as eval_report
from services.evaluation.plot import write_plots
from services.evaluation.run import CONTROLLERS, FIGURES, SIZES, evaluate
from services.harness.course import COURSE
from services.harness.lockstep import SimulationStuck

PLOT_TRACKS = 3
"""Runs per figure and size whose tracks `--plot` draws."""


def register(sub: Subparsers) -> None:
    p = sub.add_parser(
        "eval", help="the 2006 report's evaluation: every controller × figure × size × power level"
    )
    p.add_argument("--profile", default="didi", metavar="NAME|PATH")
    p.add_argument("--controllers", default=",".join(CONTROLLERS), metavar="LIST", help="comma-separated")
    p.add_argument("--figures", default=",".join(FIGURES), metavar="LIST", help="comma-separated")
    p.add_argument(
        "--sizes",
        action="append",
        default=[],
        metavar="[FIGURE=]LIST",
        help="cm or degrees, comma-separated; FIGURE=LIST for one figure, a plain LIST for every "
        "figure asked but the course (repeatable; default: the 2006 report's matrix)",
    )
    p.add_argument(
        "--powers", default=None, metavar="A-B|LIST", help="power levels, e.g. 0-7 or 2,4,7 (default: every)"
    )
    p.add_argument("--runs", type=int, default=20, metavar="N", help="robots per cell (seeds S..S+N-1)")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument(
        "--correct",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="MoveMentor's correction moves for the lejon controller (default: on)",
    )
    p.add_argument("--json", action="store_true", help="one JSON object on stdout")
    p.add_argument(
        "--markdown",
        action="store_true",
        help="the README's table: lejon beside lejon2006, the ratio, the floor",
    )
    p.add_argument("--plot", type=Path, default=None, metavar="DIR", help="write the PNGs into DIR")
    p.add_argument(
        "--recording",
        type=Path,
        default=None,
        metavar="FILE.mcap",
        help="the errors of each figure a recording (`lejon record`) holds, instead of a simulation",
    )
    p.add_argument(
        "--measured",
        type=Path,
        default=None,
        metavar="FILE",
        help="with --recording: the measured end pose of each figure, a line `x y [θ]` each (cm, degrees "
        "from the start mark), as `lejon umbmark --measure ask` takes them; stands for the truth",
    )
    p.add_argument(
        "--readme",
        type=Path,
        default=None,
        metavar="FILE",
        help="write the accuracy headline into FILE's block <!-- headline: accuracy --> (README.md: "
        "--powers 2-7 --controllers lejon,lejon2006)",
    )
    p.set_defaults(func=_eval)


def _items(option: str, value: str, known: tuple[str, ...]) -> list[str]:
    items = [v.strip() for v in value.split(",") if v.strip()]
    if not items:
        raise InvalidInput(option, f"must name at least one of {', '.join(known)}")
    for item in items:
        if item not in known:
            raise InvalidInput(option, f"unknown {item!r} (choose from {', '.join(known)})")
    return list(dict.fromkeys(items))


def _number_list(option: str, value: str) -> list[float]:
    out = []
    for item in value.split(","):
        try:
            size = float(item)
        except ValueError:
            raise InvalidInput(option, f"{item.strip()!r} is not a number") from None
        if not math.isfinite(size) or size == 0.0:
            raise InvalidInput(option, f"every size must be finite and non-zero, got {item.strip()}")
        out.append(size)
    return out


def parse_sizes(values: list[str], figures: list[str]) -> dict[str, Sequence[float]]:
    """`--sizes`: `LIST` for every figure asked but the course, `FIGURE=LIST` for one."""
    sizes: dict[str, Sequence[float]] = {}
    for value in values:
        name, sep, rest = value.partition("=")
        if sep:
            if name not in SIZES or name == "course":
                raise InvalidInput("sizes", f"unknown figure {name!r} (choose from translate, rotate, curve)")
            sizes[name] = _number_list("sizes", rest)
        else:
            for figure in figures:
                if figure != "course":
                    sizes[figure] = _number_list("sizes", value)
    return sizes


def parse_powers(value: str | None, profile: DriveParameters) -> list[int] | None:
    """`--powers`: `A-B` or a comma list of levels, each within the profile's power range."""
    if value is None:
        return None
    lo, hi = profile.power_min, profile.power_max
    levels: list[int] = []
    for item in value.split(","):
        first, sep, last = item.strip().partition("-")
        if not first.isdigit() or (sep and not last.isdigit()):
            raise InvalidInput("powers", f"give A-B or a comma list of levels, got {value!r}")
        a, b = int(first), int(last if sep else first)
        if b < a:
            raise InvalidInput("powers", f"the range {item.strip()} runs backwards")
        levels += range(a, b + 1)
    bad = [p for p in levels if not lo <= p <= hi]
    if bad:
        raise InvalidInput("powers", f"levels must be within {lo}-{hi} (the profile's), got {bad[0]}")
    return sorted(set(levels))


def command_of(args: argparse.Namespace) -> str:
    """The command line that reproduces a run: `lejon eval` and the options that differ from the
    defaults, for the markdown table's caption."""
    words = ["lejon eval"]
    defaults = {"profile": "didi", "controllers": ",".join(CONTROLLERS), "figures": ",".join(FIGURES)}
    for option, default in defaults.items():
        if getattr(args, option) != default:
            words.append(f"--{option} {getattr(args, option)}")
    words += [f"--sizes {value}" for value in args.sizes]
    if args.powers is not None:
        words.append(f"--powers {args.powers}")
    if args.runs != 20:
        words.append(f"--runs {args.runs}")
    if args.seed != 0:
        words.append(f"--seed {args.seed}")
    if not args.correct:
        words.append("--no-correct")
    return " ".join([*words, "--markdown"])


def _eval(args: argparse.Namespace) -> int:
    if args.recording is not None:
        return _eval_recording(args)
    if args.measured is not None:
        raise InvalidInput("measured", "goes with --recording")
    if args.runs < 1:
        raise InvalidInput("runs", f"must be at least 1, got {args.runs}")
    if args.seed < 0:
        raise InvalidInput("seed", f"must be a non-negative integer, got {args.seed}")
    controllers = cast(list[ControllerName], _items("controllers", args.controllers, CONTROLLERS))
    figures = _items("figures", args.figures, FIGURES)
    sizes = parse_sizes(args.sizes, figures)
    profile = load_profile(args.profile)
    powers = parse_powers(args.powers, profile)
    start = time.perf_counter()
    try:
        result = evaluate(
            profile,
            controllers=controllers,
            figures=figures,
            sizes=sizes,
            powers=powers,
            runs=args.runs,
            seed=args.seed,
            correct=args.correct,
            course=COURSE,
            tracks=PLOT_TRACKS if args.plot is not None else 0,
        )
    except SimulationStuck as error:
        print(f"lejon: eval: {error}", file=sys.stderr)
        return ExitCode.FAILED
    seconds = time.perf_counter() - start
    if args.json:
        doc = eval_report.document(
            result.rows,
            profile=args.profile,
            runs=args.runs,
            seed=args.seed,
            correct=args.correct,
            seconds=seconds,
        )
        print(json.dumps(doc, indent=2))
    elif args.markdown:
        print(eval_report.markdown(result.rows, command_of(args)), end="")
    else:
        print(eval_report.text(result.rows, seconds), end="")
    if args.json or args.markdown:  # stdout stays one document
        print(f"lejon eval: {len(result.rows)} rows in {seconds:.2f} s", file=sys.stderr)
    if args.readme is not None:
        table = headline.accuracy(result.rows, Path(args.profile).stem, args.runs)
        changed = headline.write(args.readme, "accuracy", table)
        print(f"lejon eval: {args.readme}: the accuracy headline {'written' if changed else 'unchanged'}",
              file=sys.stderr)  # fmt: skip
    if args.plot is not None:
        for path in write_plots(result, args.plot):
            print(f"plot: {path}", file=sys.stderr if args.json else sys.stdout)
    return ExitCode.DONE


def _eval_recording(args: argparse.Namespace) -> int:
    from services.recording.evaluate import figure_ends, read_measured, text
    from services.recording.read import read_recording

    measured = read_measured(args.measured) if args.measured is not None else None
    recording = read_recording(args.recording)
    ends = figure_ends(recording, measured)
    if args.json:
        print(json.dumps({"recording": str(args.recording), "complete": recording.complete,
                          "figures": [e.as_dict() for e in ends]}, indent=2))  # fmt: skip
    else:
        print(text(ends, measured is not None), end="")
    if args.plot is not None:
        from services.recording.plot import write_recording_plot

        title = f"{args.recording.name}: true (solid), odometric (dashed), targets (x)"
        path = write_recording_plot(recording, ends, args.plot, title)
        print(f"plot: {path}", file=sys.stderr if args.json else sys.stdout)
    if not ends:
        print(f"lejon eval: no figure ended in {args.recording}", file=sys.stderr)
        return ExitCode.FAILED
    return ExitCode.DONE
