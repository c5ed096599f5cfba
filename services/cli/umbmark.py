"""`lejon umbmark`: Borenstein & Feng's bidirectional square through the running daemon.

A client of the daemon (lejon_bus.client): a run is four legs and four 90° turns, `--runs`
clockwise then `--runs` counter-clockwise; with the truth the runs go one after the other (as the
in-process harness drives them), in paths of at most SubmitPath's 1000 figures queued at once;
asking the user each run is a path of its own. E_d and E_b come from the exact fit of every
run (`--method exact`, services/umbmark.py) or the paper's formulas (`--method formulas`). The return
error of a run is the true end position minus the odometric one, both relative to the run's
start: the truth from
the simulator's `rcx/truth` (the sample after the last figure's finished one: the robot has come
to rest), or typed in by the user for a real robot (`--measure ask`: put the robot on the start
mark facing +x before each run, and measure where it stopped). The formulas are in
services/umbmark.py; `--out` writes the profile with the corrected wheel diameters and axle.
"""

from __future__ import annotations

import argparse
import asyncio
import itertools
import json
import math
import sys
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any, Literal

import msgspec

from lejon_bus.client import LejonClient, NoDaemon, Refused
from lejon_bus.errors import InvalidInput
from lejon_bus.figures import relative
from lejon_bus.profile import parse_profile, profile_text
from lejon_bus.session import BusOptions, add_bus_arguments
from schemas.common import Pose
from schemas.drive import MotionEvent, SubmitPath
from schemas.figures import Figure
from schemas.profile import DriveParameters
from services.profile_patch import patch_profile
from services.umbmark import (
    DIRECTIONS,
    FRAME,
    METHODS,
    Collected,
    Direction,
    Method,
    Point,
    Run,
    Umbmark,
    corrected_geometry,
    estimate,
    exact_geometry,
    heading_error,
    return_error,
    square,
    turn,
    warm_up,
)

TRUTH_WAIT_S = 5.0
RUNS = 80
"""Runs per direction by default: the simulated NXT's slip scatters a 100 cm square's return
position by ~3.3 cm per run, so 80 runs bring E_max,syst down 13× (5 runs: 2.8×), E_d within
20 % on all of 20 robots (docs/tools/umbmark.md); ~34 min of driving for an NXT, 41 for DIDI."""
ASK_RUNS = 5
"""Runs per direction by default when a person measures each end with a tape: Borenstein and
Feng's five (2 × 5 measurements; the printed standard errors say what they pin down)."""
TURNS = 40
"""Turn runs per direction by default with --measure truth: a turn in place measures E_b (the
squares' weak side) ~160× more cheaply per second of driving; 40 × 10 laps give E_b − 1 ± 0.08‰
on the simulated NXT (the squares' 80 runs: ± 0.59‰), 11 min of driving more (DIDI 14)."""
ASK_TURNS = 5
"""Turn runs per direction by default when a person measures the headings (a protractor against
a line marked after the warm-up turn)."""
LAPS = 10
"""Whole rotations per turn run: the heading error grows with the laps, the slip's only as √laps."""
Ask = Callable[[Direction, int], Awaitable[Point]]
AskMark = Callable[[Direction], Awaitable[None]]
AskHeading = Callable[[Direction, int], Awaitable[float]]


class UmbmarkFailed(RuntimeError):
    """A run did not finish, or the truth it needs did not arrive."""


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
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


@dataclass(frozen=True)
class _Planned:
    """One run of the truth-measured sequence: a square, the warm-up turn, or a turn run."""

    kind: Literal["square", "warm-up", "turn"]
    direction: Direction
    figures: list[Figure]


def _plan(side_cm: float, runs: int, turns: int, laps: int, power: int | None) -> list[_Planned]:
    """The runs in the order `simulate_umbmark` drives them."""
    plan = [_Planned("square", d, square(side_cm, d, power)) for d in DIRECTIONS for _ in range(runs)]
    for d in DIRECTIONS if turns else ():
        plan.append(_Planned("warm-up", d, [warm_up(d, power)]))
        plan += [_Planned("turn", d, [turn(laps, d, power)]) for _ in range(turns)]
    return plan


def _paths(plan: Sequence[_Planned], most: int) -> list[list[_Planned]]:
    """Whole runs in paths of at most `most` figures (SubmitPath), in order."""
    paths: list[list[_Planned]] = [[]]
    for run in plan:
        if paths[-1] and sum(len(r.figures) for r in paths[-1]) + len(run.figures) > most:
            paths.append([])
        paths[-1].append(run)
    return paths


async def run_umbmark(
    client: LejonClient,
    side_cm: float,
    runs: int,
    axle_cm: float,
    *,
    power: int | None = None,
    ask: Ask | None = None,
    turns: int = 0,
    laps: int = 1,
    ask_mark: AskMark | None = None,
    ask_heading: AskHeading | None = None,
    timeout: float = 600.0,
    on_run: Callable[[Direction, int, Point], None] = lambda d, k, e: None,
    on_turn: Callable[[Direction, int, float], None] = lambda d, k, e: None,
) -> Umbmark:
    """Drive the runs through the daemon: `runs` squares each way, then (`turns` > 0) in each
    direction a warm-up turn and `turns` turn runs of `laps` laps. With `ask` a person measures:
    the end position of each square (relative to the start mark), and, for the turns, marks the
    heading after the warm-up (`ask_mark`) and gives it after each turn run (`ask_heading`:
    degrees from the mark, counter-clockwise positive); else the truth comes from `rcx/truth`
    (positions and headings)."""
    if ask is not None and turns and (ask_mark is None or ask_heading is None):
        raise ValueError("turns with ask: ask_mark and ask_heading are needed")
    truth: dict[int, Pose] = {}
    arrived = asyncio.Event()
    follower = None
    if ask is None:
        sub = client.truth()

        async def follow() -> None:
            async for sample in sub:
                truth[sample.seq] = sample.pose
                arrived.set()

        follower = client.bus.spawn(follow(), "umbmark truth")
    collected = Collected()
    errors, thetas, figures = collected.errors, collected.thetas, collected.figures
    turned, turn_figures = collected.turned, collected.turn_figures
    try:
        if ask is None:
            # every run one after the other, as the harness drives them (simulate_umbmark), in
            # paths of at most a path's figures (SubmitPath), all queued at once so they run on;
            # at rest before the first run: the latest truth so far (realtime), or the first one
            # the path brings (lockstep: the simulator steps only while a path runs)
            odometry_start = (await client.state()).pose
            truth_start = truth[max(truth)] if truth else None
            paths = _paths(_plan(side_cm, runs, turns, laps, power), _path_figures())
            handles = [
                await client.submit([f for r in path for f in r.figures], frame=FRAME) for path in paths
            ]
            ends = [
                e
                for h, p in zip(handles, paths, strict=True)
                for e in await h.finished(timeout=timeout * len(p))
            ]
            if any(e.kind != "finished" for e in ends):
                bad = next(e for e in ends if e.kind != "finished")
                raise UmbmarkFailed(f"figure {bad.figure_index} of the path ended {bad.kind}")
            done = 0
            counts: dict[tuple[str, Direction], int] = {}
            for run in (r for path in paths for r in path):
                mine = ends[done : done + len(run.figures)]
                done += len(run.figures)
                rest = (mine[-1].seq or 0) + 1
                await _until(partial(truth.__contains__, rest), arrived, f"no truth of sample {rest}")
                if truth_start is None:
                    truth_start = truth[min(truth)]
                end = mine[-1].global_pose
                k = counts.get((run.kind, run.direction), 0)
                counts[(run.kind, run.direction)] = k + 1
                theta = heading_error(truth_start, truth[rest], odometry_start, end)
                if run.kind == "square":
                    error = return_error(truth_start, truth[rest], odometry_start, end)
                    errors[run.direction].append(error)
                    thetas[run.direction].append(theta)
                    figures[run.direction].append(_figures(odometry_start, mine))
                    on_run(run.direction, k, error)
                elif run.kind == "turn":
                    turned[run.direction].append(theta)
                    turn_figures[run.direction].append(_figures(odometry_start, mine))
                    on_turn(run.direction, k, theta)
                truth_start, odometry_start = truth[rest], end
        else:
            for k, direction in enumerate(d for d in DIRECTIONS for _ in range(runs)):
                # one path per run: the robot goes back on its mark
                odometry_start = (await client.state()).pose
                handle = await client.submit(square(side_cm, direction, power), frame=FRAME)
                ends = await handle.finished(timeout=timeout)
                if any(e.kind != "finished" for e in ends):
                    raise UmbmarkFailed(f"{direction} run {k % runs + 1}: a figure ended {ends[-1].kind}")
                x, y = await ask(direction, k % runs)
                error = return_error(Pose(), Pose(x, y, 0.0), odometry_start, ends[-1].global_pose)
                figures[direction].append(_figures(odometry_start, ends))
                errors[direction].append(error)
                on_run(direction, k % runs, error)
            for direction in DIRECTIONS if turns else ():
                assert ask_mark is not None and ask_heading is not None
                await _drive(client, [warm_up(direction, power)], timeout, f"{direction} warm-up")
                await ask_mark(direction)
                marked = 0.0
                for k in range(turns):  # the robot stays where it turned: each run from the last
                    odometry_start = (await client.state()).pose
                    ends = await _drive(
                        client, [turn(laps, direction, power)], timeout, f"{direction} turn {k + 1}"
                    )
                    end = ends[-1].global_pose
                    heading = await ask_heading(direction, k)
                    theta = _unwrapped_error(heading - marked, end.theta_deg - odometry_start.theta_deg)
                    marked = heading
                    turned[direction].append(theta)
                    turn_figures[direction].append(_figures(odometry_start, ends))
                    on_turn(direction, k, theta)
    finally:
        if follower is not None:
            follower.cancel()
    return collected.result(side_cm, axle_cm, heading=ask is None)


def _unwrapped_error(measured_deg: float, odometric_deg: float) -> float:
    """ε_θ of a turn run whose heading a person measured modulo 360° (from the mark): the true
    change nearest the odometric one (whole laps from the ticks), minus the odometric one."""
    return (measured_deg - odometric_deg + 180.0) % 360.0 - 180.0


async def _drive(client: LejonClient, path: list[Figure], timeout: float, what: str) -> list[MotionEvent]:
    handle = await client.submit(path, frame=FRAME)
    ends = await handle.finished(timeout=timeout)
    if any(e.kind != "finished" for e in ends):
        raise UmbmarkFailed(f"{what}: a figure ended {ends[-1].kind}")
    return list(ends)


def _path_figures() -> int:
    """The most figures one path may have (SubmitPath.figures' max_length, the one source)."""
    info = msgspec.inspect.type_info(SubmitPath)
    assert isinstance(info, msgspec.inspect.StructType)
    field = next(f for f in info.fields if f.name == "figures")
    assert isinstance(field.type, msgspec.inspect.ListType) and field.type.max_length is not None
    return field.type.max_length


def _figures(start: Pose, ends: Sequence[MotionEvent]) -> Run:
    """One run's figures, each relative to where the last ended (the odometry's global poses)."""
    poses = [start, *(e.global_pose for e in ends)]
    return tuple(relative(a, b) for a, b in itertools.pairwise(poses))


async def _until(ready: Callable[[], bool], changed: asyncio.Event, failure: str) -> None:
    try:
        async with asyncio.timeout(TRUTH_WAIT_S):
            while not ready():
                changed.clear()
                await changed.wait()
    except TimeoutError:
        raise UmbmarkFailed(failure) from None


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


def report(result: Umbmark, profile: DriveParameters, method: Method = "exact") -> list[str]:
    """The return errors, the centres of gravity and what the formulas and the exact fit make of
    them; the correction is the `method`'s."""
    lines = ["| direction | run | ε x (cm) | ε y (cm) |", "| --- | --- | --- | --- |"]
    for direction, points in (("cw", result.cw), ("ccw", result.ccw)):
        lines += [f"| {direction} | {k + 1} | {x:.2f} | {y:.2f} |" for k, (x, y) in enumerate(points)]
    cw, ccw = result.cg_cw, result.cg_ccw
    geometry = corrected_geometry(profile, result, method)
    e_d, e_b = estimate(result, method)
    if result.turn_cw or result.turn_ccw:
        lines += ["", "| direction | turn run | ε θ (°) |", "| --- | --- | --- |"]
        for direction, values in (("cw", result.turn_cw), ("ccw", result.turn_ccw)):
            lines += [f"| {direction} | {k + 1} | {v:.2f} |" for k, v in enumerate(values)]
    lines += [
        "",
        f"centre of gravity: cw ({cw[0]:.2f}, {cw[1]:.2f}) cm, ccw ({ccw[0]:.2f}, {ccw[1]:.2f}) cm",
        f"E_max,syst = {result.e_max_syst_cm:.2f} cm",
        f"formulas: α = {math.degrees(result.alpha_rad):.3f}° per turn, "
        f"β = {math.degrees(result.beta_rad):.3f}° per leg, E_d = {result.e_d:.5f}, E_b = {result.e_b:.5f}",
    ]
    if method == "exact":
        fit = exact_geometry(result)
        spread = f"squares {fit.scatter_cm:.2f} cm rms"
        if math.isfinite(fit.square_theta_scatter_deg):
            spread += f", {fit.square_theta_scatter_deg:.2f}° rms"
        if math.isfinite(fit.turn_scatter_deg):
            spread += f"; turns {fit.turn_scatter_deg:.2f}° rms"
        lines.append(
            f"exact fit: E_d = {fit.e_d:.5f} ± {fit.e_d_sd:.5f}, E_b = {fit.e_b:.5f} ± {fit.e_b_sd:.5f} "
            f"(standard errors from the runs' scatter about the fit: {spread})"
        )
    lines += [
        f"E_d = D_R/D_L = {e_d:.5f}, E_b = {e_b:.5f} ({method})",
        "corrected: " + ", ".join(f"{k} = {v:.4f}" for k, v in geometry.items()),
    ]
    return lines


def as_json(result: Umbmark, method: Method = "exact") -> dict[str, Any]:
    """The runs (return errors; each run's odometric figures as [x, y, θ]) and the estimate."""
    e_d, e_b = estimate(result, method)

    def runs(figures: tuple[Run, ...]) -> list[list[list[float]]]:
        return [[[p.x_cm, p.y_cm, p.theta_deg] for p in run] for run in figures]

    return {
        "side_cm": result.side_cm,
        "axle_cm": result.axle_cm,
        "cw": [list(p) for p in result.cw],
        "ccw": [list(p) for p in result.ccw],
        "cw_figures": runs(result.cw_figures),
        "ccw_figures": runs(result.ccw_figures),
        "cw_theta": list(result.cw_theta),
        "ccw_theta": list(result.ccw_theta),
        "turn_cw": list(result.turn_cw),
        "turn_ccw": list(result.turn_ccw),
        "turn_cw_figures": runs(result.turn_cw_figures),
        "turn_ccw_figures": runs(result.turn_ccw_figures),
        "e_max_syst_cm": result.e_max_syst_cm,
        "method": method,
        "e_d": e_d,
        "e_b": e_b,
    }


def _from_json(path: Path) -> Umbmark:
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
        return Umbmark(
            float(data["side_cm"]),
            float(data["axle_cm"]),
            tuple((float(x), float(y)) for x, y in data["cw"]),
            tuple((float(x), float(y)) for x, y in data["ccw"]),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("cw_figures", [])),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("ccw_figures", [])),
            tuple(float(v) for v in data.get("cw_theta", [])),
            tuple(float(v) for v in data.get("ccw_theta", [])),
            tuple(float(v) for v in data.get("turn_cw", [])),
            tuple(float(v) for v in data.get("turn_ccw", [])),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("turn_cw_figures", [])),
            tuple(tuple(Pose(*map(float, p)) for p in run) for run in data.get("turn_ccw_figures", [])),
        )
    except (OSError, ValueError, KeyError, TypeError) as error:
        raise InvalidInput("compare", f"is not a readable `lejon umbmark --json` file ({error})") from None


def plot(
    result: Umbmark,
    out: Path,
    compare: Umbmark | None = None,
    labels: tuple[str, str] = ("earlier", "this run"),
) -> Path:
    """The return positions of both directions and their centres of gravity (matplotlib, Agg);
    `compare` (an earlier run, `labels[0]`) drawn faint under `result` (`labels[1]`)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Circle

    fig, ax = plt.subplots(figsize=(6.5, 6.0))
    runs = [(labels[0], compare, 0.35), (labels[1], result, 1.0)] if compare else [("", result, 1.0)]
    for label, r, alpha in runs:
        if r is None:
            continue
        for direction, points, colour in (("cw", r.cw, "tab:red"), ("ccw", r.ccw, "tab:blue")):
            name = f"{direction} {label}".strip()
            ax.scatter([p[0] for p in points], [p[1] for p in points], color=colour, alpha=alpha, label=name)
            cg = r.cg_cw if direction == "cw" else r.cg_ccw
            ax.scatter([cg[0]], [cg[1]], color=colour, alpha=alpha, marker="x", s=120)
        ax.add_patch(Circle((0, 0), r.e_max_syst_cm, fill=False, linestyle="--", alpha=alpha, color="grey"))
    ax.axhline(0, color="grey", lw=0.5)
    ax.axvline(0, color="grey", lw=0.5)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("ε x (cm)")
    ax.set_ylabel("ε y (cm)")
    title = f"UMBmark {result.side_cm:g} cm: E_max,syst {result.e_max_syst_cm:.2f} cm"
    if compare is not None:
        title += f" ({labels[0]} {compare.e_max_syst_cm:.2f} cm)"
    ax.set_title(title + "\n× centre of gravity, dashed: E_max,syst")
    ax.legend(loc="best", fontsize="small")
    fig.tight_layout()
    fig.savefig(out, dpi=110)
    plt.close(fig)
    return out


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
    compare = _from_json(args.compare) if args.compare is not None else None
    axle = profile.axle_effective_cm or profile.axle_cm
    ask = _ask_user if args.measure == "ask" else None

    def on_run(direction: Direction, k: int, e: Point) -> None:
        print(f"{direction} run {k + 1}: ε = ({e[0]:.2f}, {e[1]:.2f}) cm", file=sys.stderr, flush=True)

    def on_turn(direction: Direction, k: int, e: float) -> None:
        print(f"{direction} turn {k + 1}: ε θ = {e:.2f}°", file=sys.stderr, flush=True)

    async def main() -> Umbmark:
        async with LejonClient(args.robot, BusOptions.from_args(args, "client")) as client:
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
    except Refused as error:
        print(f"lejon: refused {error.field}: {error.rule}", file=sys.stderr)
        return 2
    except NoDaemon as error:
        print(f"lejon: {error} (is `lejon run` running? see --connect)", file=sys.stderr)
        return 3
    except (UmbmarkFailed, TimeoutError) as error:
        print(f"lejon: umbmark: {error or 'a run timed out'}", file=sys.stderr)
        return 1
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
    return 0
