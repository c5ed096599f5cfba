"""`lejon eval --recording`: the three errors of each figure a recording holds, computed as `lejon
eval` computes them (services.evaluation.run: `pose_errors`, `summarise`), from what the bus
carried instead of a fresh simulation. Pure: a Recording in, rows out.

Per figure (a `finished`, `cancelled` or `failed` event of `drive/event/*`):

- target: where the drive-model steered the figure's first leg to — its `steer/command` setup's
  reference, seen from the odometric pose at that moment (the commanded end pose in the path's
  frame, as a global pose);
- odometry: the event's global pose (what the robot believed);
- truth: the simulator's `rcx/truth` of the time base after the one the figure finished on (as the
  harness takes it), anchored where the path began: the true pose relative to the true pose of
  the sample its first figure started on (`steer/odometry`'s seq less its time base), composed
  onto the odometric pose of the path's `accepted` event (sample 0, where a recording that began
  with the robot often lacks it, is the simulator's origin). Matched by seq, not by the order the
  messages were recorded in: a daemon puts its events from another thread than its samples, so
  across keys the order is not kept (without `steer/odometry`, the last truth recorded before the
  `accepted` event, or the origin where there is none). None where nothing was recorded
  on `rcx/truth` (a real robot), unless a measured end pose is given (`measured`, in cm and
  degrees from the start mark, x ahead, y left: what `lejon umbmark --measure ask` takes).

Errors as in `lejon eval`: truth error = truth against target, odometry error = truth against
odometry, control error = odometry against target, each split along and across the commanded end
heading.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import msgspec
import numpy as np

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import compose, relative
from schemas.common import Pose
from schemas.drive import TERMINAL_EVENTS, MotionEvent
from schemas.rcx import TruthPose
from schemas.steer import SteerCommand, SteerSetup
from services.evaluation.run import Errors, pose_errors, summarise
from services.recording.read import Recording
from services.recording.scene import leg_end


@dataclass(frozen=True)
class FigureEnd:
    robot: str
    command_id: str
    figure_index: int
    kind: str
    """The terminal event: finished, cancelled, failed."""
    target: Pose
    odometry: Pose
    truth: Pose | None
    time_s: float | None
    """The figure's time on the robot's clock (`rcx/sensors` time), MoveMentor's moves included."""
    truth_error: Errors | None
    odometry_error: Errors | None
    control_error: Errors

    def as_dict(self) -> dict[str, object]:
        def pose(p: Pose | None) -> object:
            return None if p is None else msgspec.to_builtins(p)

        def errs(e: Errors | None) -> object:
            return None if e is None else e.as_dict()

        return {
            "robot": self.robot,
            "command_id": self.command_id,
            "figure_index": self.figure_index,
            "kind": self.kind,
            "target": pose(self.target),
            "odometry": pose(self.odometry),
            "truth": pose(self.truth),
            "time_s": self.time_s,
            "truth_error": errs(self.truth_error),
            "odometry_error": errs(self.odometry_error),
            "control_error": errs(self.control_error),
        }


HEADER = (
    f"{'robot':<8} {'path':<10} {'#':>3} {'end':<9} | {'target x':>8} {'y':>7} {'θ':>7} | "
    f"{'truth cm':>8} {'°':>6} | {'odometry cm':>11} {'°':>6} | {'control cm':>10} {'°':>6} | {'time s':>6}"
)


def text(ends: Sequence[FigureEnd], measured: bool = False) -> str:
    """One line per figure: where it was steered to, the three errors (position cm, heading °)."""
    truth = "the measured end poses" if measured else "rcx/truth"
    lines = [f"lejon eval --recording: {len(ends)} figures; truth from {truth}", HEADER]

    def pair(e: Errors | None, width: int) -> str:
        return f"{'—':>{width}} {'—':>6}" if e is None else f"{e.position_cm:{width}.2f} {e.heading_deg:6.2f}"

    for e in ends:
        t = e.target
        time_s = "—" if e.time_s is None else f"{e.time_s:.1f}"
        lines.append(
            f"{e.robot:<8} {e.command_id:<10} {e.figure_index:>3} {e.kind:<9} | "
            f"{t.x_cm:8.1f} {t.y_cm:7.1f} {t.theta_deg:7.1f} | {pair(e.truth_error, 8)} | "
            f"{pair(e.odometry_error, 11)} | {pair(e.control_error, 10)} | {time_s:>6}"
        )
    return "\n".join(lines) + "\n"


def errors(actual: Pose, reference: Pose, heading_deg: float) -> Errors:
    a = np.array([[actual.x_cm, actual.y_cm, actual.theta_deg]])
    r = np.array([[reference.x_cm, reference.y_cm, reference.theta_deg]])
    return summarise(pose_errors(a, r, np.array([heading_deg])))[0]


@dataclass
class _Path:
    odometry_start: Pose
    truth_start: Pose


def figure_ends(recording: Recording, measured: Sequence[Pose] | None = None) -> list[FigureEnd]:
    """Every figure's end in the recording, in order; `measured` (one pose per figure, in order)
    stands for the truth where given."""
    odometry: dict[str, Pose] = {}
    truth: dict[str, list[TruthPose]] = {}
    targets: dict[tuple[str, str, int], Pose] = {}
    """Each figure's commanded end: its first leg's end from the odometric pose it started at,
    which its `started` event says (a daemon puts its events from another thread than its
    steering commands, so a recorder may take the previous figure's `finished` after this
    one's set-up, seen under load); the pose last seen where there is no `started`."""
    legs: dict[tuple[str, str, int], Pose] = {}
    """Each figure's first leg's end relative to the pose it started at."""
    starts: dict[tuple[str, str, int], Pose] = {}
    """Each figure's odometric pose at its start, from its `started` event."""
    started: dict[tuple[str, str, int], float] = {}
    sample_ms: dict[str, float] = {}
    paths: dict[tuple[str, str], _Path] = {}
    first_sample: dict[tuple[str, str], int] = {}
    """Per path, the sample its first figure started on (every key keeps its own order)."""
    ends: list[tuple[str, MotionEvent]] = []
    for m in recording.bus():
        robot, suffix = m.key.split("/", 2)[1:]
        if suffix == "rcx/sensors":
            sample_ms[robot] = msgspec.json.decode(m.payload, type=_Timed).time_ms
        elif suffix == "rcx/truth":
            truth.setdefault(robot, []).append(msgspec.json.decode(m.payload, type=TruthPose))
        elif suffix == "steer/command":
            command = msgspec.json.decode(m.payload, type=SteerCommand)
            if isinstance(command, SteerSetup) and command.params.reference is not None:
                here = odometry.get(robot, Pose())
                leg = leg_end(command.params.reference)
                figure = (robot, command.command_id, command.figure_index)
                targets.setdefault(figure, compose(here, leg))
                legs.setdefault(figure, leg)
                started.setdefault(figure, sample_ms.get(robot, 0.0))  # 0: the clock at power-on
        elif suffix.startswith("drive/event/"):
            event = msgspec.json.decode(m.payload, type=MotionEvent)
            figure = (robot, event.command_id, event.figure_index)
            if event.kind == "started":
                starts.setdefault(figure, event.global_pose)
            if event.kind == "accepted":
                seen = truth.get(robot)
                paths[(robot, event.command_id)] = _Path(event.global_pose, seen[-1].pose if seen else Pose())
            odometry[robot] = event.global_pose
            if event.kind in TERMINAL_EVENTS:
                ends.append((robot, event))
        elif suffix == "drive/report":
            odometry[robot] = msgspec.json.decode(m.payload, type=_Report).global_pose
        elif suffix == "steer/odometry":
            steered = msgspec.json.decode(m.payload, type=_Steered)
            first_sample.setdefault((robot, steered.command_id), steered.seq - steered.time_base)
    for figure, leg in legs.items():
        if figure in starts:
            targets[figure] = compose(starts[figure], leg)
    true_at = {robot: {t.seq: t.pose for t in poses} for robot, poses in truth.items()}
    for (robot, command_id), seq in first_sample.items():
        start = true_at.get(robot, {}).get(seq, Pose() if seq == 0 else None)  # 0: the simulator's origin
        if (robot, command_id) in paths and start is not None:
            paths[(robot, command_id)] = _Path(paths[(robot, command_id)].odometry_start, start)
    out = []
    for i, (robot, event) in enumerate(ends):
        figure = (robot, event.command_id, event.figure_index)
        target = targets.get(figure)
        if target is None:
            continue  # ended before it was steered (cancelled in the queue)
        path = paths.get((robot, event.command_id), _Path(Pose(), Pose()))
        true: Pose | None = None
        after = next((t for t in truth.get(robot, []) if event.seq is not None and t.seq > event.seq), None)
        if measured is not None and i < len(measured):
            true = compose(path.odometry_start, measured[i])
        elif after is not None:
            true = compose(path.odometry_start, relative(path.truth_start, after.pose))
        heading = target.theta_deg
        out.append(
            FigureEnd(
                robot,
                event.command_id,
                event.figure_index,
                event.kind,
                target,
                event.global_pose,
                true,
                None
                if after is None or figure not in started
                else (after.time_ms - started[figure]) / 1000.0,
                None if true is None else errors(true, target, heading),
                None if true is None else errors(true, event.global_pose, heading),
                errors(event.global_pose, target, heading),
            )
        )
    return out


class _Report(msgspec.Struct):
    global_pose: Pose


class _Timed(msgspec.Struct):
    time_ms: float


class _Steered(msgspec.Struct):
    seq: int
    command_id: str
    time_base: int


def read_measured(path: Path) -> list[Pose]:
    """A measured end pose per line, in the figures' order: `x y` or `x y θ` (cm from the start
    mark, x ahead, y left; degrees counter-clockwise), spaces or commas, as `lejon umbmark
    --measure ask` takes them typed in; `#` starts a comment. A pose without θ keeps θ = 0."""
    if not path.is_file():
        raise InvalidInput("measured", f"no such file: {path}")
    out = []
    for n, line in enumerate(path.read_text().splitlines(), 1):
        text = line.split("#", 1)[0].replace(",", " ").split()
        if not text:
            continue
        try:
            values = [float(v) for v in text]
        except ValueError:
            raise InvalidInput("measured", f"line {n}: numbers expected, got {line.strip()!r}") from None
        if len(values) not in (2, 3) or not all(math.isfinite(v) for v in values):
            raise InvalidInput("measured", f"line {n}: give x y or x y θ, got {line.strip()!r}")
        out.append(Pose(*values))
    return out
