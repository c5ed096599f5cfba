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

import msgspec

from lejon_bus.errors import InvalidInput
from lejon_bus.figures import ORIGIN, compose, path_errors
from lejon_bus.navigation import PathNavigator, path_legs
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
        self.hold = False
        """No figure starts (an e-stop is in effect, access.py): the queue waits until released."""

    # -- clients -------------------------------------------------------------------------------------

    def submit(self, request: SubmitPath) -> tuple[SubmitReply, list[Effect]]:
        """Use case "set up a motion" for a whole path: validate and plan every figure, then queue
        and start when the drive is free. Nothing changes before every check has passed."""
        try:
            request = _validated(request)
            if self._closed:
                raise InvalidInput("command_id", "the drive-model is shutting down and accepts no path")
            path_legs(request.figures, self.profile)  # every leg planned before anything is queued
        except InvalidInput as error:
            return Rejected(error.field, error.rule), []
        if request.command_id is not None and (known := self._known.get(request.command_id)):
            if known.figures == request.figures and known.frame == request.frame:  # a retry: the first
                # answer again, never queued twice
                return msgspec.structs.replace(known.accepted, terminal=known.outcome()), []
            return Rejected("command_id", f"{request.command_id!r} is already used by a different path"), []
        waiting = self._waiting_figures()
        if waiting + len(request.figures) > self.queue_limit:
            rule = f"queue full: {waiting} figures wait, at most {self.queue_limit} may (retry later)"
            return Rejected("figures", rule), []
        command_id = request.command_id or self._new_id()
        ahead = len(self._queue) + (self._current is not None)
        accepted = Accepted(command_id, ahead, len(request.figures))
        path = _Path(command_id, list(request.figures), accepted, frame=request.frame, client=request.client)
        self._known.add(path)
        self._queue.append(path)
        effects: list[Effect] = [self._event("accepted", command_id, 0, Pose())]
        return path.accepted, effects + self._start_next()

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
        if not self._is_running(msg.command_id, msg.figure_index):
            return []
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

    def on_finished(self, msg: SteeringFinished) -> list[Effect]:
        """SteeringFinishedEvent → MotionFinishedEvent, and at once the next figure (lockstep needs both)."""
        if not self._is_running(msg.command_id, msg.figure_index):
            return []
        # In PAUSED the steerer reached the target before it saw our pause (a race on the bus): the
        # leg is finished all the same, so it ends as from MOVING.
        path = self._running_path()
        assert path.navigator is not None
        self._state = next_state(State.MOVING, Action.FINISH)
        self._base, self._local = compose(self._base, msg.pose), Pose()
        end = path.navigator.finished(msg.pose)
        path.figure_local = local = compose(path.figure_local, msg.pose)
        path.figure_time_base += msg.time_base + 1
        if end is None:  # the figure's next leg, or one of MoveMentor's moves: no event
            return self._setup_leg(path)
        reason = "" if end.within else _outside(end.residual, self.profile)
        finished = self._event(
            "finished",
            msg.command_id,
            msg.figure_index,
            local,
            reason,
            msg.seq,
            self._base,
            end.corrections,
            end.residual,
        )
        path.figure_local, path.figure_time_base = ORIGIN, 0
        self._next_figure()
        return [finished, *self._start_next()]

    # -- presence and lifetime ------------------------------------------------------------------------

    def on_presence(self, *, steerer: bool, rcx: bool) -> list[Effect]:
        """No figure starts without both; losing one fails the running figure and the rest of its path."""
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
        return self._start_next()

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
            effects += self._start_next()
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
        """IDLE → SETUP → MOVING for the next figure, when there is one and both services are alive."""
        if self._state is not State.IDLE or self._closed or self.hold or not (self._steerer and self._rcx):
            return []
        truncated: list[Effect] = []
        path = self._current
        if path is not None and path.end_after is not None and self._index > path.end_after:
            reason = "lease lapsed: the figure finished, the rest is cancelled"  # its holder chose `finish`
            truncated = self._drop_current(self._index, reason)
        if self._current is None:
            if not self._queue:
                return truncated
            self._current, self._index = self._queue.popleft(), 0
            path = self._current
            path.navigator = PathNavigator(self.profile, path.figures, frame=path.frame)
        path, index = self._current, self._index
        return [*truncated, *self._setup_leg(path), self._event("started", path.command_id, index, Pose())]

    def _setup_leg(self, path: _Path) -> list[Effect]:
        """IDLE → SETUP → MOVING for the navigator's current leg of the running figure."""
        assert path.navigator is not None
        params = path.navigator.params()  # every leg was planned at submit: this cannot refuse
        self._state = next_state(self._state, Action.SETUP)
        self._local = Pose()
        setup = SteerSetup(path.command_id, self._index, params, self.controller)
        self._state = next_state(self._state, Action.START)
        return [setup, SteerMove(path.command_id, self._index)]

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
        return event

    def _done(self, affected: list[str]) -> Done:
        return Done(_MOTION_STATE[self._state], affected)

    def _new_id(self) -> str:
        while True:
            self._issued += 1
            command_id = f"{self.id_prefix}-{self._issued}"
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
