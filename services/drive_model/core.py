"""The drive-model core (report 3.1 use cases, 3.3.3 states): a FIFO of figure paths, one figure at a time.

Pure and deterministic: each call takes one input (a client request, a steerer message, a presence
change) and returns the reply and the effects to publish, in order. The bus adapter (`service.py`)
owns the session, the clock and the liveliness tokens; this class owns every rule, so the rules can
be tested without a bus.

Invariants: a path's figures run back to back and are never interleaved with another path's; every
figure of every accepted path ends with exactly one terminal event (finished, cancelled, failed); a
refused request changes nothing.
"""

from __future__ import annotations

import itertools
from collections import deque
from collections.abc import Callable

import msgspec

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import ORIGIN, compose, path_errors
from lejon_bus.navigation import FigureEnd, PathNavigator, path_legs
from schemas.common import Pose
from schemas.drive import (
    STATE_FIGURES,
    Accepted,
    Cancel,
    Clear,
    ControlReply,
    ControlRequest,
    CurrentFigure,
    Done,
    DriveState,
    EventKind,
    MotionEvent,
    MotionReport,
    MotionState,
    PathStatus,
    Pause,
    QueuedPath,
    Rejected,
    ResetPose,
    Resume,
    StateRequest,
    StatusReply,
    StatusRequest,
    SubmitPath,
    SubmitReply,
)
from schemas.profile import ControllerName, DriveParameters
from schemas.rcx import MotorCommand
from schemas.steer import (
    SteerCancel,
    SteerCommand,
    SteeringFinished,
    SteerMove,
    SteerOdometry,
    SteerPause,
    SteerSetup,
)
from services.drive_model.history import PathBook
from services.drive_model.history import PathRecord as _Path
from services.drive_model.loss import brake, loss_bound_cm
from services.drive_model.state_machine import Action, State, TransitionError, next_state

Effect = MotionEvent | MotionReport | SteerCommand | MotorCommand
"""What the adapter publishes: events and reports to the clients, commands to the steerer, and
a stop to the RCX when the steerer is lost mid-figure (`loss.py`)."""

RESTARTED = "drive-model restarted"
"""The reason of the `failed` of every figure the drive-model had accepted and not ended at a crash."""
QUEUE_LIMIT = 10_000
"""Figures that may wait (queued paths and the rest of the running one) unless the daemon says
otherwise (`lejon run --queue-limit`): beyond it a submit is Rejected ("queue full"), so that
`state`, `cancel --all` and `clear` stay small and quick."""

_MOTION_STATE: dict[State, MotionState] = {
    State.IDLE: "IDLE",
    State.SETUP: "SETUP",
    State.MOVING: "MOVING",
    State.PAUSED: "PAUSED",
}


class DriveModelCore:
    """The 2006 report's DriveModel/DDModel, with a queue of paths in front of it."""

    def __init__(
        self,
        profile: DriveParameters,
        controller: ControllerName | None = None,
        id_prefix: str = "cmd",
        queue_limit: int = QUEUE_LIMIT,
    ) -> None:
        self.profile = profile
        self.controller = controller
        self.id_prefix = id_prefix
        self.queue_limit = queue_limit
        self._state = State.IDLE
        self._queue: deque[_Path] = deque()
        """Accepted paths that have not started yet."""
        self._current: _Path | None = None
        """The path whose figure `_index` runs (or starts next, when IDLE)."""
        self._index = 0
        self._base = Pose()
        """Global pose at the start of the current figure: every ended figure's final local pose composed."""
        self._local = Pose()
        """Local pose of the running figure (from the steerer's odometry)."""
        self._known = PathBook()
        """Every active path, and the outcome of the last ended ones (retries, status queries)."""
        self._issued = 0
        self._steerer = False
        self._rcx = False
        self._closed = False
        self._last_seq = 0
        """The RCX sample of the last odometry: the seq of a stop sent on loss."""
        self._uncertainty_cm = 0.0
        """How far the global pose may be off beyond odometry: the steerer was lost mid-figure."""
        self._restored = False
        """The global pose came from the journal after a restart: nobody knows what moved meanwhile."""
        self._orphaned: tuple[str, int] | None = None
        """The last figure whose odometry came although it does not run here (`_orphan`)."""
        self._emitted: list[MotionEvent] = []
        """The events made since a guarded handler began (`_guarded`): published even if it raises."""
        self.internal_errors = 0
        """Exceptions a handler raised (a defect): each failed its figure cleanly (`_guarded`)."""
        self.last_error: Exception | None = None
        self.hold = False
        """No figure starts (an e-stop is in effect, access.py): the queue waits until released."""

    # -- clients -------------------------------------------------------------------------------------

    def submit(self, request: SubmitPath) -> tuple[SubmitReply, list[Effect]]:
        """Use case "set up a motion" for a whole path: validate and plan every figure, then queue
        and start when the drive is free. Nothing changes before every check has passed."""
        admitted = self.admit(request)
        if not isinstance(admitted, _Path):
            return admitted, []
        return self.enqueue(admitted)

    def admit(self, request: SubmitPath) -> SubmitReply | _Path:
        """Every check of a submit, changing nothing: the reply (a refusal, or the first answer
        to a retry) or the path `enqueue` takes, its id chosen. Between the two the adapter
        journals the path: a journal that cannot write refuses the submit before anything
        changed (`service.py`)."""
        try:
            request = _validated(request)
            if self._closed:
                raise InvalidInput("command_id", "the drive-model is shutting down and accepts no path")
            path_legs(request.figures, self.profile)  # every leg planned before anything is queued
        except InvalidInput as error:
            return Rejected(error.field, error.rule)
        if request.command_id is not None and (known := self._known.get(request.command_id)):
            if known.figures == request.figures and known.frame == request.frame:  # a retry: the first
                # answer again, never queued twice
                return msgspec.structs.replace(known.accepted, terminal=known.outcome())
            return Rejected("command_id", f"{request.command_id!r} is already used by a different path")
        waiting = self._waiting_figures()
        if waiting + len(request.figures) > self.queue_limit:
            rule = f"queue full: {waiting} figures wait, at most {self.queue_limit} may (retry later)"
            return Rejected("figures", rule)
        command_id = request.command_id or self._next_id()
        ahead = len(self._queue) + (self._current is not None)
        accepted = Accepted(command_id, ahead, len(request.figures))
        return _Path(command_id, list(request.figures), accepted, frame=request.frame, client=request.client)

    def enqueue(self, path: _Path) -> tuple[SubmitReply, list[Effect]]:
        """Queue a path `admit` returned (nothing may have changed since) and start it when the
        drive is free."""
        command_id = path.command_id
        self._issued = self.issued_with(path)
        self._known.add(path)
        self._queue.append(path)
        effects: list[Effect] = [self._event("accepted", command_id, 0, Pose())]
        return path.accepted, effects + self._guarded("submit", self._start_next)

    def control(self, request: ControlRequest) -> tuple[ControlReply, list[Effect]]:
        """Use cases "pause", "resume", "cancel a motion", and the queue's clear and reset-pose."""
        try:
            if isinstance(request, Pause):
                return self._pause()
            if isinstance(request, Resume):
                return self._resume()
            if isinstance(request, Cancel):
                return self._cancel(request)
            if isinstance(request, Clear):
                affected, effects = self._clear()
                return self._done(affected), effects
            if isinstance(request, ResetPose):
                return self._reset_pose()
        except TransitionError as error:
            return Rejected("state", str(error)), []
        except InvalidInput as error:
            return Rejected(error.field, error.rule), []
        raise TypeError(f"not a control request: {request!r}")  # unreachable for the typed union

    def drive_state(self, request: StateRequest | None = None) -> DriveState:
        """Use case "get a motion report", for the state queryable: a summary and one page of the queue."""
        request = request or StateRequest()
        current = None
        if self._current is not None and self._state is not State.IDLE:
            figure = self._current.figures[self._index]
            current = CurrentFigure(self._current.command_id, self._index, figure, self._current.client)
        page = itertools.islice(self._queue, request.offset, request.offset + request.limit)
        return DriveState(
            state=_MOTION_STATE[self._state],
            current=current,
            queue=[
                QueuedPath(p.command_id, p.figures[:STATE_FIGURES], len(p.figures), p.client) for p in page
            ],
            pose=compose(self._base, self._local),
            local_pose=self._local,
            steerer_alive=self._steerer,
            rcx_alive=self._rcx,
            pose_uncertainty_cm=self._uncertainty_cm,
            pose_uncertain=self._restored or self._uncertainty_cm > 0,
            queue_offset=request.offset,
            queued_paths=len(self._queue),
            queued_figures=self._waiting_figures(),
            queue_limit=self.queue_limit,
        )

    def status(self, request: StatusRequest) -> StatusReply:
        """Where the path with this id is: queued, running, ended (with its outcome) or unknown."""
        path = self._known.get(request.command_id)
        if path is None:
            return PathStatus(request.command_id, "unknown")
        count, outcome = len(path.figures), path.outcome()
        if path.ended:
            return PathStatus(path.command_id, "ended", count, outcome, client=path.client)
        if path is self._current:
            return PathStatus(path.command_id, "running", count, outcome, client=path.client)
        position = next(i for i, p in enumerate(self._queue) if p is path) + (self._current is not None)
        return PathStatus(path.command_id, "queued", count, outcome, position, path.client)

    # -- steerer ---------------------------------------------------------------------------------------

    def on_odometry(self, msg: SteerOdometry) -> list[Effect]:
        """A MotionReport for each odometry of the running figure; stale messages are ignored."""
        return self._guarded("odometry", lambda: self._on_odometry(msg))

    def _on_odometry(self, msg: SteerOdometry) -> list[Effect]:
        if not self._is_running(msg.command_id, msg.figure_index):
            return self._orphan(msg)
        assert self._current is not None and self._current.navigator is not None
        self._local = msg.pose
        self._last_seq = msg.seq
        lateral, directional = path_errors(self._current.navigator.current.figure, msg.pose)
        return [
            MotionReport(
                command_id=msg.command_id,
                figure_index=msg.figure_index,
                time_base=self._current.figure_time_base + msg.time_base,
                state=_MOTION_STATE[self._state],
                pose=self._figure_pose(),
                global_pose=compose(self._base, msg.pose),
                lateral_error_cm=lateral,
                directional_error_deg=directional,
            )
        ]

    def _orphan(self, msg: SteerOdometry) -> list[Effect]:
        """Odometry of a figure that is not the running one: late odometry of an ended figure, or
        motion this drive-model did not start (it restarted, or another one set it up). The
        steerer is told to cancel it, once per figure: a cancel names its figure, so the steerer
        drops nothing else (a late message of an ended figure costs one ignored cancel)."""
        figure = (msg.command_id, msg.figure_index)
        if figure == self._orphaned:
            return []
        self._orphaned = figure
        return [SteerCancel(*figure)]

    def on_finished(self, msg: SteeringFinished) -> list[Effect]:
        """SteeringFinishedEvent → MotionFinishedEvent, and at once the next figure (lockstep needs both)."""
        return self._guarded("finished", lambda: self._on_finished(msg))

    def _on_finished(self, msg: SteeringFinished) -> list[Effect]:
        if not self._is_running(msg.command_id, msg.figure_index):
            return []
        # In PAUSED the steerer reached the target before it saw our pause (a race on the bus): the
        # leg is finished all the same, so it ends as from MOVING.
        path = self._running_path()
        assert path.navigator is not None
        self._state = next_state(State.MOVING, Action.FINISH)
        self._base, self._local = compose(self._base, msg.pose), Pose()
        end = path.navigator.finished(msg.pose)
        path.figure_local = compose(path.figure_local, msg.pose)
        path.figure_time_base += msg.time_base + 1
        effects: list[Effect] = []
        if end is None:  # the figure's next leg, or one of MoveMentor's moves: no event
            step = self._next_leg(path)
            if not isinstance(step, FigureEnd):
                return step if self._state is State.MOVING else step + self._start_next()
            end = step
        effects.append(self._end_figure(path, end, msg.seq))
        return effects + self._start_next()

    # -- presence and lifetime ------------------------------------------------------------------------

    def on_presence(self, *, steerer: bool, rcx: bool) -> list[Effect]:
        """No figure starts without both; losing one fails the running figure and the rest of its path."""
        return self._guarded("presence", lambda: self._on_presence(steerer, rcx))

    def _on_presence(self, steerer: bool, rcx: bool) -> list[Effect]:
        self._steerer, self._rcx = steerer, rcx
        missing = [name for name, alive in (("steerer", steerer), ("rcx", rcx)) if not alive]
        if not missing:
            return self._start_next()
        if self._state is State.IDLE:
            return []
        self._state = next_state(self._state, Action.FAIL)
        return self._lost() + self._abort("failed", f"{' and '.join(missing)} not alive")

    def on_stalled(self, reason: str) -> list[Effect]:
        """No odometry for a moving figure although steerer and RCX look alive: a hung loop keeps its
        liveliness token for the whole lease, so the adapter's watchdog says so. The figure fails, and
        the next path starts: if the loop stays stuck it fails the same way, so every figure ends."""
        return self._guarded("stall", lambda: self._on_stalled(reason))

    def _on_stalled(self, reason: str) -> list[Effect]:
        if self._state is not State.MOVING:
            return []
        self._state = next_state(self._state, Action.FAIL)
        return self._lost() + self._abort("failed", reason) + self._start_next()

    def restore(self, issued: int, base: Pose, paths: list[_Path]) -> list[Effect]:
        """After a restart, from the journal (`journal.py`): the id sequence goes on, the global pose
        is restored but marked uncertain (the robot may have moved meanwhile), and every figure that
        was accepted and had not ended gets exactly one `failed`. Nothing starts by itself (IEC
        60204-1: a reset never restarts a machine): the restored paths have all ended."""
        self._issued = max(self._issued, issued)
        self._base = base
        self._restored = bool(paths) or issued > 0 or base != Pose()  # a first start knows its pose
        effects: list[Effect] = []
        for path in paths:
            self._known.add(path)
            for i in range(len(path.figures)):
                if i not in path.terminal:
                    effects.append(self._event("failed", path.command_id, i, Pose(), RESTARTED))
        return effects

    def release(self) -> list[Effect]:
        """The e-stop was resumed: the queue may start again (access.py)."""
        self.hold = False
        return self._guarded("release", self._start_next)

    def end_after_figure(self, command_id: str) -> None:
        """The running path ends with its running figure: the rest is cancelled when it finishes."""
        if self._current is not None and self._current.command_id == command_id:
            self._current.end_after = self._index

    @property
    def running(self) -> _Path | None:
        """The path whose figure runs (or starts next), None when nothing runs."""
        return self._current

    def queued(self) -> list[_Path]:
        """The paths waiting, in order."""
        return list(self._queue)

    def path(self, command_id: str) -> _Path | None:
        """The record of an accepted path (active, or ended and not yet forgotten)."""
        return self._known.get(command_id)

    @property
    def moving(self) -> bool:
        """A figure is driven (MOVING): its wheels should turn."""
        return self._state is State.MOVING

    @property
    def issued(self) -> int:
        """The last number of the id sequence (`cmd-N`), for the journal."""
        return self._issued

    @property
    def base_pose(self) -> Pose:
        """The global pose at the start of the current figure (every ended figure composed)."""
        return self._base

    def shutdown(self, reason: str) -> list[Effect]:
        """Stop the running figure and cancel every remaining one; accept nothing afterwards."""
        self._closed = True
        return self._cancel_current(reason) + self._drop_queued(list(self._queue), reason)

    # -- the use cases --------------------------------------------------------------------------------

    def _pause(self) -> tuple[ControlReply, list[Effect]]:
        self._state = next_state(self._state, Action.PAUSE)
        path = self._running_path()
        figure, where = self._figure_and_global()
        effects: list[Effect] = [
            SteerPause(path.command_id, self._index),
            self._event("paused", path.command_id, self._index, figure, global_pose=where),
        ]
        return self._done([path.command_id]), effects

    def _resume(self) -> tuple[ControlReply, list[Effect]]:
        self._state = next_state(self._state, Action.RESUME)
        path = self._running_path()
        figure, where = self._figure_and_global()
        effects: list[Effect] = [
            SteerMove(path.command_id, self._index),
            self._event("resumed", path.command_id, self._index, figure, global_pose=where),
        ]
        return self._done([path.command_id]), effects

    def _cancel(self, request: Cancel) -> tuple[ControlReply, list[Effect]]:
        reason = "cancelled by a client"
        if request.all:
            affected = [self._current.command_id] if self._current is not None else []
            effects = self._cancel_current(reason)
            cleared, dropped = self._clear(reason)
            return self._done(affected + cleared), effects + dropped
        command_id = request.command_id
        if self._current is not None and self._current.command_id == command_id:
            effects = self._cancel_current(reason)
            effects += self._guarded("cancel", self._start_next)
            return self._done([command_id]), effects
        queued = [p for p in self._queue if p.command_id == command_id]
        if not queued:
            raise InvalidInput("command_id", f"no running or queued path has the id {command_id!r}")
        return self._done([queued[0].command_id]), self._drop_queued(queued, reason)

    def _cancel_current(self, reason: str) -> list[Effect]:
        if self._current is None:
            return []
        if self._state is State.IDLE:  # between two figures of a path: nothing runs on the steerer
            return self._drop_current(self._index, reason)
        self._state = next_state(self._state, Action.CANCEL)
        return self._abort("cancelled", reason)

    def _clear(self, reason: str = "cleared") -> tuple[list[str], list[Effect]]:
        paths = list(self._queue)
        return [p.command_id for p in paths], self._drop_queued(paths, reason)

    def _reset_pose(self) -> tuple[ControlReply, list[Effect]]:
        if self._state is not State.IDLE or self._current is not None:
            state = self._state.value
            raise InvalidInput("state", f"cannot reset-pose in state {state} while a figure runs")
        self._base = self._local = Pose()
        self._uncertainty_cm, self._restored = 0.0, False
        return self._done([]), []

    # -- figures --------------------------------------------------------------------------------------

    def _start_next(self) -> list[Effect]:
        """IDLE → SETUP → MOVING for the next figure, when there is one, both services are alive and
        no e-stop holds the queue. A figure whose legs all stand (`PathNavigator.standing`) starts
        and finishes at once, and the one after it starts: a loop, since a path of 999 such figures
        may end in one call. A path whose lease lapsed with `finish` ends after its running figure."""
        effects: list[Effect] = []
        while (
            self._state is State.IDLE and not self._closed and not self.hold and self._steerer and self._rcx
        ):
            path = self._current
            if path is not None and path.end_after is not None and self._index > path.end_after:
                reason = (
                    "lease lapsed: the figure finished, the rest is cancelled"  # its holder chose `finish`
                )
                effects += self._drop_current(self._index, reason)
            if self._current is None:
                if not self._queue:
                    break
                self._current, self._index = self._queue.popleft(), 0
                path = self._current
                path.navigator = PathNavigator(self.profile, path.figures, frame=path.frame)
            path, index = self._current, self._index
            started = self._event("started", path.command_id, index, Pose())
            step = self._next_leg(path)
            if isinstance(step, FigureEnd):
                effects += [started, self._end_figure(path, step, None)]
            elif self.moving:  # a leg runs on the steerer
                return [*effects, *step, started]
            else:  # the figure failed without moving: its path's rest is cancelled, the next starts
                effects += [started, *step]
        return effects

    def _next_leg(self, path: _Path) -> list[Effect] | FigureEnd:
        """IDLE → SETUP → MOVING for the first leg of the running figure that needs motion: the
        steerer's set-up and move. Legs that stand end where the robot is, without motion; when
        every leg left stands, the figure's end (the caller says `finished`). A leg that cannot
        be planned (unreachable: a leg that does not stand is at least half a tick, and every
        figure was checked at submit) fails the figure (IDLE, its terminal event and the path's
        rest), never half-changes the drive-model."""
        navigator = path.navigator
        assert navigator is not None
        while navigator.standing:
            end = navigator.stand()
            if end is not None:
                return end
        try:
            params = navigator.params()
        except InvalidInput as error:
            return self._fail_idle(f"figure {self._index} cannot be steered: {error.field}: {error.rule}")
        self._state = next_state(self._state, Action.SETUP)
        self._local = Pose()
        setup = SteerSetup(path.command_id, self._index, params, self.controller)
        self._state = next_state(self._state, Action.START)
        return [setup, SteerMove(path.command_id, self._index)]

    def _end_figure(self, path: _Path, end: FigureEnd, seq: int | None) -> MotionEvent:
        """The `finished` of the running figure (state IDLE, its legs composed into the base)."""
        reason = "" if end.within else _outside(end.residual, self.profile)
        finished = self._event(
            "finished",
            path.command_id,
            self._index,
            path.figure_local,
            reason,
            seq,
            self._base,
            end.corrections,
            end.residual,
        )
        path.figure_local, path.figure_time_base = ORIGIN, 0
        self._next_figure()
        return finished

    def _fail_idle(self, reason: str) -> list[Effect]:
        """The running figure fails between two of its legs (nothing runs on the steerer): its
        `failed`, and `cancelled` for the rest of its path."""
        path, index = self._running_path(), self._index
        failed = self._event(
            "failed", path.command_id, index, path.figure_local, reason, global_pose=self._base
        )
        path.figure_local, path.figure_time_base = ORIGIN, 0
        self._next_figure()
        return [failed, *self._drop_current(index + 1, f"figure {index} failed: {reason}")]

    def _abort(self, kind: EventKind, reason: str) -> list[Effect]:
        """End the figure on the steerer (state already IDLE): its terminal event, then its path's rest."""
        path, index = self._running_path(), self._index
        figure, where = self._figure_and_global()
        effects: list[Effect] = [
            SteerCancel(path.command_id, index),
            self._event(kind, path.command_id, index, figure, reason, global_pose=where),
        ]
        self._base, self._local = where, Pose()  # the robot did move
        path.figure_local, path.figure_time_base = ORIGIN, 0
        self._next_figure()
        rest = reason if kind == "cancelled" else f"figure {index} failed: {reason}"
        return effects + self._drop_current(index + 1, rest)

    def _next_figure(self) -> None:
        assert self._current is not None
        self._index += 1
        if self._index >= len(self._current.figures):
            self._current, self._index = None, 0

    def _drop_current(self, start: int, reason: str) -> list[Effect]:
        """`cancelled` for the current path's figures from `start` on; the path ends."""
        path, self._current, self._index = self._current, None, 0
        if path is None:
            return []
        return [
            self._event("cancelled", path.command_id, i, Pose(), reason)
            for i in range(start, len(path.figures))
        ]

    def _drop_queued(self, paths: list[_Path], reason: str) -> list[Effect]:
        for path in paths:
            self._queue.remove(path)
        return [
            self._event("cancelled", path.command_id, i, Pose(), reason)
            for path in paths
            for i in range(len(path.figures))
        ]

    def account(self, increment: Pose) -> bool:
        """The motion after a lost figure's last odometry, counted from the RCX (`coast.py`): the
        global pose takes it and the loss's uncertainty goes. Refused (False) once a figure runs."""
        if self._state is not State.IDLE or self._current is not None or self._uncertainty_cm <= 0:
            return False
        self._base = compose(self._base, increment)
        self._uncertainty_cm = max(0.0, self._uncertainty_cm - loss_bound_cm(self.profile))
        return True

    def _lost(self) -> list[Effect]:
        """The steerer is gone (or hung) mid-figure: brake the motors from here, and the pose is
        uncertain by what the robot can drive before the stop takes effect."""
        self._uncertainty_cm += loss_bound_cm(self.profile)
        return [brake(self._last_seq)]

    # -- a defect never wedges the drive-model ---------------------------------------------------------

    def _guarded(self, what: str, handler: Callable[[], list[Effect]]) -> list[Effect]:
        """`handler()`; should it raise (a defect: `internal_errors` counts it, and the stateful
        test in tests/ asserts it never happens), the events it made are kept, the running path
        fails cleanly (`_drop_broken`: one terminal event for each of its figures left, the
        steerer cancelled) and the next path starts, so that the state and every path's status
        agree again. Bounded: each further failure drops one more path."""
        self._emitted = []
        try:
            return handler()
        except Exception as error:
            failure: Exception = error
        effects: list[Effect] = list(self._emitted)
        for _ in range(len(self._queue) + 2):
            self.internal_errors += 1
            self.last_error = failure
            self._emitted = []
            effects += self._drop_broken(f"internal error on {what}: {type(failure).__name__}: {failure}")
            try:
                return effects + self._start_next()
            except Exception as error:
                effects += self._emitted
                failure = error
        self._state, self._current = State.IDLE, None  # unreachable: the queue was dropped path by path
        return effects

    def _drop_broken(self, reason: str) -> list[Effect]:
        """The running path ends whatever its state: `failed` for its figure, `cancelled` for the
        rest, none for a figure that has its terminal event already."""
        path, index = self._current, self._index
        self._state, self._current, self._index, self._local = State.IDLE, None, 0, Pose()
        if path is None:
            return []
        effects: list[Effect] = [SteerCancel(path.command_id, index)]
        for i in range(index, len(path.figures)):
            if i not in path.terminal:
                kind: EventKind = "failed" if i == index else "cancelled"
                rest = reason if i == index else f"figure {index} failed: {reason}"
                effects.append(self._event(kind, path.command_id, i, Pose(), rest))
        return effects

    # -- helpers --------------------------------------------------------------------------------------

    def _is_running(self, command_id: str, figure_index: int) -> bool:
        return (
            self._state in (State.MOVING, State.PAUSED)
            and self._current is not None
            and self._current.command_id == command_id
            and self._index == figure_index
        )

    def _figure_pose(self) -> Pose:
        """The running figure's pose from its start: its ended legs (MoveMentor's moves among
        them) composed with the running leg's odometry."""
        return compose(self._running_path().figure_local, self._local)

    def _figure_and_global(self) -> tuple[Pose, Pose]:
        """(the figure's pose, the global pose): the base holds the figure's ended legs already."""
        return self._figure_pose(), compose(self._base, self._local)

    def _running_path(self) -> _Path:
        assert self._current is not None, "a figure runs in SETUP, MOVING and PAUSED"
        return self._current

    def _event(
        self,
        kind: EventKind,
        command_id: str,
        index: int,
        local: Pose,
        reason: str = "",
        seq: int | None = None,
        global_pose: Pose | None = None,
        corrections: int = 0,
        residual: Pose | None = None,
    ) -> MotionEvent:
        """`global_pose` None: the base ⊕ `local` (a figure whose legs are composed passes it)."""
        where = compose(self._base, local) if global_pose is None else global_pose
        path = self._known.get(command_id)
        client = path.client if path is not None else ""
        event = MotionEvent(kind, command_id, index, local, where, reason, seq, corrections, residual, client)
        self._known.record(event)  # the outcome outlives the event (history.py)
        self._emitted.append(event)
        return event

    def _done(self, affected: list[str]) -> Done:
        return Done(_MOTION_STATE[self._state], affected)

    def issued_with(self, path: _Path) -> int:
        """The id sequence once `path` (from `admit`) is queued: on, if `admit` chose its id (or a
        client chose the one the sequence would have: it is skipped either way)."""
        if path.command_id == self._next_id():
            return int(path.command_id.rsplit("-", 1)[1])
        return self._issued

    def _next_id(self) -> str:
        """The next id of the sequence that no known path has (`enqueue` takes it)."""
        issued = self._issued
        while True:
            issued += 1
            command_id = f"{self.id_prefix}-{issued}"
            if command_id not in self._known:
                return command_id

    def _waiting_figures(self) -> int:
        """Figures not yet started or running: the queued paths' and the rest of the current one."""
        rest = len(self._current.figures) - self._index if self._current is not None else 0
        return rest + sum(len(p.figures) for p in self._queue)


def _outside(residual: Pose, profile: DriveParameters) -> str:
    """A correction that gave up says how far off the odometric end pose still is."""
    moves = profile.movementor.max_moves
    return (
        f"MoveMentor gave up after {moves} moves: {residual.x_cm:+.2f} cm along, "
        f"{residual.y_cm:+.2f} cm across, {residual.theta_deg:+.1f}° off the commanded pose"
    )


def _validated(request: SubmitPath) -> SubmitPath:
    """Check the wire constraints (id pattern, path length) of a Struct built in Python, not decoded."""
    try:
        return msgspec.convert(msgspec.to_builtins(request), SubmitPath)
    except msgspec.ValidationError as error:
        raise InvalidInput.from_msgspec(error) from error
