"""The fleet as the page shows it: a pure core fed by the bus adapter, drained once per frame.

Why a core of its own: 100 robots at 10 reports/s each are 1000 messages/s, but a page draws at
most one frame per robot per tick. So messages only update the latest state of their robot and
mark it dirty; `take_updates()` (once per tick) hands out one update per dirty robot with what is
new since the last tick (track points, events), and `snapshot()` the whole picture for a page that
connects. No I/O, no clock: the adapter passes the receive time in (`rx_ms`).

Tracks are thinned (a point only after `TRACK_STEP_CM` of travel) and bounded (`TRACK_POINTS`), so
neither the server nor the page grows without bound on a long run. A jump larger than
`TRACK_JUMP_CM` between two reports breaks the line (a `None` point). After reset-pose (a state at
the origin while no figure runs) the odometric track starts again at the origin with a break,
however near: odometry is what the robot believes, and the reset changes the belief, not where the
robot is, so the true track goes on.
"""

from __future__ import annotations

import collections
import math
from dataclasses import dataclass, field
from typing import Any, TypeVar

import msgspec

from lejon_bus.figures import compose, relative
from lejon_bus.navigation import path_target_poses
from schemas.common import Pose
from schemas.drive import DriveState, MotionEvent, MotionReport
from schemas.figures import Figure

TRACK_POINTS = 2000
TRACK_STEP_CM = 0.5
TRACK_JUMP_CM = 20.0
EVENTS_KEPT = 12
KNOWN_PATHS = 256
"""Figures of this many paths are remembered (to draw the rest of a running path)."""

Point = tuple[float, float] | None


def _pose(p: Pose) -> list[float]:
    return [round(p.x_cm, 2), round(p.y_cm, 2), round(p.theta_deg, 2)]


class Track:
    """A thinned, bounded polyline; `fresh` holds the points added since the last `take_fresh`."""

    def __init__(self) -> None:
        self.points: collections.deque[Point] = collections.deque(maxlen=TRACK_POINTS)
        self.fresh: list[Point] = []
        self._last: tuple[float, float] | None = None

    def add(self, pose: Pose) -> None:
        x, y = round(pose.x_cm, 2), round(pose.y_cm, 2)
        if self._last is not None:
            step = math.hypot(x - self._last[0], y - self._last[1])
            if step < TRACK_STEP_CM:
                return
            if step > TRACK_JUMP_CM:
                self._append(None)
        self._append((x, y))
        self._last = (x, y)

    def restart(self, pose: Pose) -> None:
        """Start again at `pose` with a break, however near: the pose was set, not driven."""
        if self._last is not None:
            self._append(None)
        self._last = None
        self.add(pose)

    def _append(self, point: Point) -> None:
        self.points.append(point)
        self.fresh.append(point)
        if len(self.fresh) > TRACK_POINTS:
            del self.fresh[: len(self.fresh) - TRACK_POINTS]

    def take_fresh(self) -> list[Point]:
        fresh, self.fresh = self.fresh, []
        return fresh


@dataclass
class RobotView:
    robot: str
    presence: dict[str, bool] = field(default_factory=dict)
    state: str = "UNKNOWN"
    pose: Pose | None = None
    truth: Pose | None = None
    report: MotionReport | None = None
    rx_ms: float = 0.0
    """When the latest report was received (the adapter's wall clock, ms since the epoch)."""
    track: Track = field(default_factory=Track)
    truth_track: Track = field(default_factory=Track)
    events: collections.deque[dict[str, Any]] = field(
        default_factory=lambda: collections.deque(maxlen=EVENTS_KEPT)
    )
    fresh_events: list[dict[str, Any]] = field(default_factory=list)
    drive: dict[str, Any] | None = None
    """The last DriveState as the page draws it (current, queue, commanded path)."""
    drive_changed: bool = False
    presence_changed: bool = False


class FleetView:
    """Every robot the page shows; `robots` None: any robot that shows up (`--all`)."""

    def __init__(self, robots: list[str] | None = None) -> None:
        self.fixed = robots is not None
        self.robots: dict[str, RobotView] = {r: RobotView(r) for r in robots or []}
        self.dirty: set[str] = set(self.robots)
        self.state_wanted: set[str] = set(self.robots)
        self.known_paths: collections.OrderedDict[str, list[Figure]] = collections.OrderedDict()
        self.path_starts: collections.OrderedDict[str, Pose] = collections.OrderedDict()
        """The global pose of each path's first `started` event: where its commanded track begins."""

    def _robot(self, robot: str) -> RobotView | None:
        view = self.robots.get(robot)
        if view is None and not self.fixed:
            view = self.robots[robot] = RobotView(robot)
            self.state_wanted.add(robot)
        if view is not None:
            self.dirty.add(robot)
        return view

    # -- what the bus says ------------------------------------------------------------------------

    def on_presence(self, robot: str, service: str, alive: bool) -> None:
        view = self._robot(robot)
        if view is None:
            return
        view.presence[service] = alive
        view.presence_changed = True
        if service == "drive-model" and alive:
            self.state_wanted.add(robot)

    def on_report(self, robot: str, report: MotionReport, rx_ms: float) -> None:
        view = self._robot(robot)
        if view is None:
            return
        view.report, view.rx_ms = report, rx_ms
        view.pose, view.state = report.global_pose, report.state
        view.track.add(report.global_pose)

    def on_truth(self, robot: str, pose: Pose) -> None:
        if robot not in self.robots:  # truth alone (every time base, also idle) adds no robot
            return
        view = self.robots[robot]
        moved = view.truth is None or (view.truth.x_cm, view.truth.y_cm, view.truth.theta_deg) != (
            pose.x_cm,
            pose.y_cm,
            pose.theta_deg,
        )
        if moved:
            view.truth = pose
            view.truth_track.add(pose)
            self.dirty.add(robot)

    def on_event(self, robot: str, event: MotionEvent, at_ms: float) -> None:
        view = self._robot(robot)
        if view is None:
            return
        line = {
            "kind": event.kind,
            "command_id": event.command_id,
            "figure_index": event.figure_index,
            "global_pose": _pose(event.global_pose),
            "reason": event.reason,
            "client": event.client,
            "at_ms": at_ms,
        }
        view.events.append(line)
        view.fresh_events.append(line)
        del view.fresh_events[:-EVENTS_KEPT]
        view.pose = event.global_pose
        if event.kind == "started" and event.figure_index == 0:
            _bounded_put(self.path_starts, event.command_id, event.global_pose)
        if event.kind in ("started", "resumed"):
            view.state = "MOVING"
        elif event.kind == "paused":
            view.state = "PAUSED"
        self.state_wanted.add(robot)

    def on_state(self, robot: str, state: DriveState) -> None:
        view = self._robot(robot)
        if view is None:
            return
        for path in state.queue:
            self.remember(path.command_id, path.figures)
        if _reset(view.pose, state):
            view.track.restart(state.pose)  # the odometric track; the true one goes on
        view.state, view.pose = state.state, state.pose
        commanded = self.commanded(state)
        if commanded is None and view.drive is not None and view.drive["commanded"] is not None:
            commanded = {**view.drive["commanded"], "done": True}  # the last path stays, drawn faded
        view.drive = {
            "current": None if state.current is None else msgspec.to_builtins(state.current),
            "queue": [
                {"command_id": p.command_id, "figures": p.figure_count or len(p.figures), "client": p.client}
                for p in state.queue
            ],
            "queued_paths": state.queued_paths,
            "commanded": commanded,
            "lease": None if state.lease is None else msgspec.to_builtins(state.lease),
            "stopped": state.stopped,
            "estop": list(state.estop),
            "pose_uncertain": state.pose_uncertain,
            "pose_uncertainty_cm": round(state.pose_uncertainty_cm, 1),
            "steerer_alive": state.steerer_alive,
            "rcx_alive": state.rcx_alive,
        }
        view.drive_changed = True

    def remember(self, command_id: str, figures: list[Figure]) -> None:
        """The figures of a path (submitted from the page, or seen queued)."""
        _bounded_put(self.known_paths, command_id, list(figures))

    def commanded(self, state: DriveState) -> dict[str, Any] | None:
        """The commanded figures of the running path (from its first figure, where its figures are
        known) and of the queued paths, and the pose they start from; None when nothing runs.

        DriveState names only the running figure and the queued paths: the other figures of the
        running path are drawn when they are known (`remember`: submitted here, or seen queued),
        from the pose of the path's first `started` event, as the demo's plot draws its course."""
        figures: list[Figure] = []
        start = state.pose
        if state.current is not None:
            current = state.current
            start = compose(state.pose, relative(state.local_pose, Pose()))
            path = self.known_paths.get(current.command_id)
            if path is not None and current.figure_index < len(path):
                done = path_target_poses(path[: current.figure_index])
                if current.command_id in self.path_starts:
                    start = self.path_starts[current.command_id]
                elif done:  # back to where the path started, by its commanded figures
                    start = compose(start, relative(done[-1], Pose()))
                figures += path
            else:
                figures.append(current.figure)
        for queued in state.queue:
            figures += queued.figures
        if not figures:
            return None
        return {"start": _pose(start), "figures": msgspec.to_builtins(figures), "done": False}

    # -- what the page gets -----------------------------------------------------------------------

    def take_state_requests(self) -> list[str]:
        wanted, self.state_wanted = sorted(self.state_wanted), set()
        return wanted

    def take_updates(self) -> dict[str, dict[str, Any]]:
        """One update per robot changed since the last call: its latest state and what is new."""
        updates = {robot: self._update(self.robots[robot], full=False) for robot in sorted(self.dirty)}
        self.dirty.clear()
        return updates

    def snapshot(self) -> dict[str, dict[str, Any]]:
        """Every robot in full, for a page that just connected (changes nothing): call it right
        after `take_updates`, so that the next updates hold only what is newer."""
        return {robot: self._update(view, full=True) for robot, view in sorted(self.robots.items())}

    def _update(self, view: RobotView, full: bool) -> dict[str, Any]:
        update: dict[str, Any] = {"state": view.state, "gone": gone(view)}
        if view.pose is not None:
            update["pose"] = _pose(view.pose)
        if view.truth is not None:
            update["truth"] = _pose(view.truth)
        if view.report is not None:
            r = view.report
            update["report"] = {
                "command_id": r.command_id,
                "figure_index": r.figure_index,
                "time_base": r.time_base,
                "lateral_error_cm": round(r.lateral_error_cm, 2),
                "directional_error_deg": round(r.directional_error_deg, 2),
            }
            update["rx_ms"] = view.rx_ms
        if full:
            update["full"] = True
            update["presence"] = dict(view.presence)
            update["track"] = list(view.track.points)
            update["truth_track"] = list(view.truth_track.points)
            update["events"] = list(view.events)
            update["drive"] = view.drive
            return update
        update["track"] = view.track.take_fresh()
        update["truth_track"] = view.truth_track.take_fresh()
        update["events"], view.fresh_events = view.fresh_events, []
        if view.presence_changed:
            update["presence"], view.presence_changed = dict(view.presence), False
        if view.drive_changed:
            update["drive"], view.drive_changed = view.drive, False
        return update


def _reset(shown: Pose | None, state: DriveState) -> bool:
    """Whether the state says the pose was set back to the origin (reset-pose) while no figure ran:
    it differs from the pose shown, and no report or event moved it there."""
    origin = (state.pose.x_cm, state.pose.y_cm, state.pose.theta_deg) == (0.0, 0.0, 0.0)
    return origin and state.current is None and shown is not None and shown != state.pose


def gone(view: RobotView) -> list[str]:
    """The services of a robot that were seen and are absent now: its state is then only what the
    page last knew, not what the robot does (a dead drive-model says nothing)."""
    return sorted(service for service, alive in view.presence.items() if not alive)


K = TypeVar("K")
V = TypeVar("V")


def _bounded_put(store: collections.OrderedDict[K, V], key: K, value: V) -> None:
    store[key] = value
    store.move_to_end(key)
    while len(store) > KNOWN_PATHS:
        store.popitem(last=False)
