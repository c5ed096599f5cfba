"""UMBmark through the running daemon: the runs a client drives and the errors it collects.

A run is four legs and four 90° turns, `runs` clockwise then `runs` counter-clockwise; with the
truth the runs go one after the other (as the in-process harness drives them, `core.simulate_umbmark`),
in paths of at most SubmitPath's 1000 figures queued at once; asking a person each run is a path of
its own. The return error of a run is the true end position minus the odometric one, both relative
to the run's start: the truth from the simulator's `rcx/truth` (the sample after the last figure's
finished one: the robot has come to rest), or given by a person for a real robot (put on the start
mark facing +x before each run, and measured where it stopped). `core` estimates E_d and E_b.
"""

from __future__ import annotations

import contextlib
import itertools
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass
from typing import Literal

import msgspec

from lejon_bus.client import LejonClient
from lejon_bus.figures import relative, wrap_deg
from schemas.common import Pose
from schemas.drive import MotionEvent, SubmitPath
from schemas.figures import Figure
from services.calibration.umbmark.core import (
    DIRECTIONS,
    FRAME,
    Collected,
    Direction,
    Point,
    Run,
    Umbmark,
    heading_error,
    return_error,
    square,
    turn,
    warm_up,
)
from services.harness.truth import TruthRecorder, rest_seq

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
    collected = Collected()
    errors, thetas, figures = collected.errors, collected.thetas, collected.figures
    turned, turn_figures = collected.turned, collected.turn_figures
    async with contextlib.AsyncExitStack() as stack:
        if ask is None:
            truth = await stack.enter_async_context(TruthRecorder(client))
            # every run one after the other, as the harness drives them (simulate_umbmark), in
            # paths of at most a path's figures (SubmitPath), all queued at once so they run on;
            # at rest before the first run: the latest truth so far (realtime), or the first one
            # the path brings (lockstep: the simulator steps only while a path runs)
            odometry_start = (await client.state()).pose
            truth_start = truth.latest()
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
                rest = rest_seq(mine[-1]) or 1
                if not await truth.wait_for([rest], TRUTH_WAIT_S):
                    raise UmbmarkFailed(f"no truth of sample {rest}")
                if truth_start is None:
                    truth_start = truth.poses[min(truth.poses)]
                at_rest = truth.poses[rest]
                end = mine[-1].global_pose
                k = counts.get((run.kind, run.direction), 0)
                counts[(run.kind, run.direction)] = k + 1
                theta = heading_error(truth_start, at_rest, odometry_start, end)
                if run.kind == "square":
                    error = return_error(truth_start, at_rest, odometry_start, end)
                    errors[run.direction].append(error)
                    thetas[run.direction].append(theta)
                    figures[run.direction].append(_figures(odometry_start, mine))
                    on_run(run.direction, k, error)
                elif run.kind == "turn":
                    turned[run.direction].append(theta)
                    turn_figures[run.direction].append(_figures(odometry_start, mine))
                    on_turn(run.direction, k, theta)
                truth_start, odometry_start = at_rest, end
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
    return collected.result(side_cm, axle_cm, heading=ask is None)


def _unwrapped_error(measured_deg: float, odometric_deg: float) -> float:
    """ε_θ of a turn run whose heading a person measured modulo 360° (from the mark): the true
    change nearest the odometric one (whole laps from the ticks), minus the odometric one."""
    return wrap_deg(measured_deg - odometric_deg)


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
