"""`lejon eval`: the 2006 report's evaluation (chapter 4.2) as a product feature.

Every cell (controller × figure × size × power level) drives `runs` simulated robots (seeds
S..S+runs−1, each robot its own E_d, E_b and motor spread) through the same engine, controllers
and physics the services run (`simulate_paths`), and sets three errors side by side:

- truth error: the true end pose against the commanded one — what the user gets;
- odometry error: the true against the odometric end pose — what the rotation sensors could not
  see, the floor under any controller that steers by them alone;
- control error: the odometric against the commanded end pose — what the controller left undone.

Each as means of absolute values (and their standard deviation) of the position error, the
heading error, and the position error split along and across the commanded end heading. The
baselines run as the 2006 software did: their own controller, each figure relative to where the
previous one ended, no MoveMentor; `lejon` runs as the drive-model runs it (path frame, MoveMentor
unless `correct=False`). Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import msgspec
import numpy as np

from lejon_bus.kinematics import FloatArray
from schemas.common import Pose
from schemas.figures import Curve, Figure, Rotate, Translate
from schemas.profile import ControllerName, DriveParameters
from services.harness.batch import PathRuns, simulate_paths

FigureName = str
CONTROLLERS: tuple[ControllerName, ...] = ("lejon", "lejon2006", "ppt1", "open-loop")
FIGURES: tuple[FigureName, ...] = ("translate", "rotate", "curve", "course")
SIZES: dict[FigureName, tuple[float, ...]] = {
    "translate": (50.0, 100.0, 200.0, 400.0),
    "rotate": (45.0, 90.0, 180.0, 360.0),
    "curve": (45.0, 90.0, 180.0, 360.0),
    "course": (0.0,),
}
CURVE_RADIUS_CM = 50.0
"""The 2006 report's curve table 4.5 drives R = 50 cm."""


@dataclass(frozen=True)
class Errors:
    """Means of absolute values: position, heading, along and across the commanded end heading."""

    position_cm: float
    heading_deg: float
    along_cm: float
    lateral_cm: float

    def as_dict(self) -> dict[str, float]:
        return {
            "position_cm": self.position_cm,
            "heading_deg": self.heading_deg,
            "along_cm": self.along_cm,
            "lateral_cm": self.lateral_cm,
        }


def pose_errors(actual: FloatArray, reference: FloatArray, heading_deg: FloatArray) -> FloatArray:
    """(N, 4) signed errors of `actual` against `reference` ((N, 3) x, y, θ°): position, heading,
    along and lateral, the split in the frame of `heading_deg` (the commanded end heading)."""
    dx = actual[:, 0] - reference[:, 0]
    dy = actual[:, 1] - reference[:, 1]
    t = np.radians(heading_deg)
    along = np.cos(t) * dx + np.sin(t) * dy
    lateral = -np.sin(t) * dx + np.cos(t) * dy
    return np.stack([np.hypot(dx, dy), actual[:, 2] - reference[:, 2], along, lateral], axis=1)


def summarise(errors: FloatArray) -> tuple[Errors, Errors]:
    """The means of absolute values and their standard deviations."""
    mean = np.mean(np.abs(errors), axis=0)
    sd = np.std(np.abs(errors), axis=0)
    return Errors(*(float(v) for v in mean)), Errors(*(float(v) for v in sd))


@dataclass(frozen=True)
class Row:
    controller: ControllerName
    figure: FigureName
    size: float
    power: int
    runs: int
    target: Pose
    truth: Pose
    """Mean true end pose (the 2006 report's M)."""
    odometry: Pose
    """Mean odometric end pose (the 2006 report's B)."""
    truth_error: Errors
    odometry_error: Errors
    control_error: Errors
    truth_error_sd: Errors
    odometry_error_sd: Errors
    control_error_sd: Errors
    time_s: float
    """Mean time of the figure (the whole course), MoveMentor's moves included."""
    corrections: float
    """Mean MoveMentor moves per figure."""

    def as_dict(self) -> dict[str, object]:
        return {
            "controller": self.controller,
            "figure": self.figure,
            "size": self.size,
            "power": self.power,
            "runs": self.runs,
            "target": msgspec.to_builtins(self.target),
            "truth": msgspec.to_builtins(self.truth),
            "odometry": msgspec.to_builtins(self.odometry),
            "truth_error": self.truth_error.as_dict(),
            "odometry_error": self.odometry_error.as_dict(),
            "control_error": self.control_error.as_dict(),
            "truth_error_sd": self.truth_error_sd.as_dict(),
            "odometry_error_sd": self.odometry_error_sd.as_dict(),
            "control_error_sd": self.control_error_sd.as_dict(),
            "time_s": self.time_s,
            "corrections": self.corrections,
        }


def figure_path(figure: FigureName, size: float, power: int, course: Sequence[Figure]) -> list[Figure]:
    """The path one cell drives."""
    if figure == "translate":
        return [Translate(size, power=power)]
    if figure == "rotate":
        return [Rotate(size, power=power)]
    if figure == "curve":
        return [Curve(CURVE_RADIUS_CM, size, power=power)]
    if figure == "course":
        return [_with_power(f, power) for f in course]
    raise ValueError(f"figures: unknown figure {figure!r} (choose from {', '.join(FIGURES)})")


def _with_power(figure: Figure, power: int) -> Figure:
    return msgspec.structs.replace(figure, power=power)


@dataclass(frozen=True)
class Cell:
    figure: FigureName
    size: float
    power: int


@dataclass
class Evaluation:
    rows: list[Row] = field(default_factory=list)
    tracks: dict[tuple[ControllerName, FigureName, float], list[tuple[list[Pose], list[Pose]]]] = field(
        default_factory=dict
    )
    """A few runs' true and odometric tracks per controller and figure, for the plots."""


def cells(
    figures: Sequence[FigureName], sizes: dict[FigureName, Sequence[float]], powers: Sequence[int]
) -> list[Cell]:
    return [Cell(f, s, p) for f in figures for s in sizes[f] for p in powers]


def evaluate(
    profile: DriveParameters,
    *,
    controllers: Sequence[ControllerName] = CONTROLLERS,
    figures: Sequence[FigureName] = FIGURES,
    sizes: dict[FigureName, Sequence[float]] | None = None,
    powers: Sequence[int] | None = None,
    runs: int = 20,
    seed: int = 0,
    correct: bool = True,
    course: Sequence[Figure] = (),
    tracks: int = 0,
) -> Evaluation:
    """Every cell on `runs` robots, one batch per controller."""
    sizes = {**SIZES, **(sizes or {})}
    levels = list(range(profile.power_min, profile.power_max + 1)) if powers is None else list(powers)
    grid = cells(figures, sizes, levels)
    seeds = [seed + r for _ in grid for r in range(runs)]
    paths = [figure_path(c.figure, c.size, c.power, course) for c in grid for _ in range(runs)]
    out = Evaluation()
    for name in controllers:
        ours = name == "lejon"
        traced = _traced(grid, runs, tracks)
        result = simulate_paths(
            profile,
            paths,
            seeds,
            controller=name,
            correct=correct if ours else False,
            frame="path" if ours else "figure",
            track=traced,
        )
        for j, cell in enumerate(grid):
            part = range(j * runs, (j + 1) * runs)
            out.rows.append(_row(name, cell, result, part, profile))
        for j, cell in enumerate(grid):
            for i in range(j * runs, (j + 1) * runs):
                if i in result.truth_track:
                    key = (name, cell.figure, cell.size)
                    out.tracks.setdefault(key, []).append((result.truth_track[i], result.odometry_track[i]))
    return out


def _traced(grid: Sequence[Cell], runs: int, tracks: int) -> list[int]:
    """The first `tracks` runs of the highest power level's cell of every figure and size."""
    if tracks <= 0:
        return []
    top = max(c.power for c in grid)
    return [j * runs + r for j, c in enumerate(grid) if c.power == top for r in range(min(tracks, runs))]


def _row(name: ControllerName, cell: Cell, result: PathRuns, part: range, profile: DriveParameters) -> Row:
    def last(poses: list[list[Pose]]) -> FloatArray:
        return np.array([[p[-1].x_cm, p[-1].y_cm, p[-1].theta_deg] for p in (poses[i] for i in part)])

    target, truth, odometry = last(result.target), last(result.truth), last(result.odometry)
    heading = target[:, 2]
    truth_e, truth_sd = summarise(pose_errors(truth, target, heading))
    odo_e, odo_sd = summarise(pose_errors(truth, odometry, heading))
    control_e, control_sd = summarise(pose_errors(odometry, target, heading))
    steps = np.array([sum(result.steps[i]) for i in part], dtype=np.float64)
    moves = np.array([np.mean(result.corrections[i]) for i in part], dtype=np.float64)
    seconds = profile.time_base_ms / 1000.0
    return Row(
        name,
        cell.figure,
        cell.size,
        cell.power,
        len(part),
        Pose(*(float(v) for v in target[0])),
        Pose(*(float(v) for v in truth.mean(axis=0))),
        Pose(*(float(v) for v in odometry.mean(axis=0))),
        truth_e,
        odo_e,
        control_e,
        truth_sd,
        odo_sd,
        control_sd,
        float(steps.mean() * seconds),
        float(moves.mean()),
    )


def summary(rows: Sequence[Row]) -> list[dict[str, object]]:
    """Per controller and figure: the mean of the cells' errors, time and corrections."""
    out: list[dict[str, object]] = []
    keys = sorted({(r.controller, r.figure) for r in rows}, key=lambda k: (CONTROLLERS.index(k[0]), k[1]))
    for controller, figure in keys:
        part = [r for r in rows if r.controller == controller and r.figure == figure]
        out.append(
            {
                "controller": controller,
                "figure": figure,
                "cells": len(part),
                "truth_position_cm": _mean(r.truth_error.position_cm for r in part),
                "truth_heading_deg": _mean(r.truth_error.heading_deg for r in part),
                "truth_along_cm": _mean(r.truth_error.along_cm for r in part),
                "odometry_position_cm": _mean(r.odometry_error.position_cm for r in part),
                "odometry_heading_deg": _mean(r.odometry_error.heading_deg for r in part),
                "control_position_cm": _mean(r.control_error.position_cm for r in part),
                "control_heading_deg": _mean(r.control_error.heading_deg for r in part),
                "time_s": _mean(r.time_s for r in part),
                "corrections": _mean(r.corrections for r in part),
            }
        )
    return out


def _mean(values: Iterable[float]) -> float:
    data = list(values)
    return float(np.mean(data)) if data else math.nan
