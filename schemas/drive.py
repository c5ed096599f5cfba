"""Clients ↔ drive-model: submit, control, state, reports and events (report 3.1, 3.3.1)."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.clients import ANONYMOUS, ClientId, Lease, LeaseState
from schemas.common import NonNegativeFloat, NonNegativeInt, Pose
from schemas.figures import Figure, Frame

MotionState = Literal["IDLE", "SETUP", "MOVING", "PAUSED"]
CommandId = Annotated[str, msgspec.Meta(min_length=1, max_length=128, pattern=r"^[A-Za-z0-9_.:-]+$")]


class SubmitPath(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """A path of one or more figures; its figures are never interleaved with another path's."""

    figures: Annotated[list[Figure], msgspec.Meta(min_length=1, max_length=1000)]
    command_id: CommandId | None = None
    """Client-chosen id; a retry with the same id and content is answered with the first reply."""
    frame: Frame = "path"
    """path: each figure is steered to its commanded end pose in the path's frame (the
    composition of the commanded figures from the path's start), so the errors of one figure do
    not carry into the next; figure: each figure relative to where the previous one ended (the
    2006 report's rule, 1.3.3)."""
    client: ClientId = ANONYMOUS
    """Who submits it (`--as`, `LEJON_CLIENT`, user@host); on `drive/submit/<client>` it is that
    key's chunk (or empty)."""


class Accepted(
    msgspec.Struct,
    frozen=True,
    tag="accepted",
    tag_field="type",
    forbid_unknown_fields=True,
    omit_defaults=True,
):
    """A queued path (or a retry of one); `terminal` is left out of the JSON while empty."""

    command_id: str
    queue_position: NonNegativeInt
    """0: this path runs now; n: n paths run before it."""
    figure_count: NonNegativeInt
    terminal: list[MotionEvent] = []
    """A retry: the terminal events the path has had so far (all of them once it has ended), so
    that the client need not wait for events that went by before it asked."""


class Rejected(msgspec.Struct, frozen=True, tag="rejected", tag_field="type", forbid_unknown_fields=True):
    """A refused request: it changed nothing."""

    field: str
    rule: str


SubmitReply = Accepted | Rejected


class Pause(msgspec.Struct, frozen=True, tag="pause", tag_field="type", forbid_unknown_fields=True):
    """Pause the running figure: the caller's own, or anyone's with the lease or as supervisor."""

    client: ClientId = ANONYMOUS


class Resume(msgspec.Struct, frozen=True, tag="resume", tag_field="type", forbid_unknown_fields=True):
    """Resume the paused figure (as pause); after an e-stop, once every endpoint released it."""

    client: ClientId = ANONYMOUS


class Cancel(msgspec.Struct, frozen=True, tag="cancel", tag_field="type", forbid_unknown_fields=True):
    """Cancel one path by id (running or queued), or with all=true every path."""

    command_id: CommandId | None = None
    all: bool = False
    """Every path of the caller (of everybody: with the lease, or as supervisor)."""
    client: ClientId = ANONYMOUS

    def __post_init__(self) -> None:
        if (self.command_id is None) == (not self.all):
            raise ValueError("command_id: give either a command_id or all=true, not both or neither")


class Clear(msgspec.Struct, frozen=True, tag="clear", tag_field="type", forbid_unknown_fields=True):
    """Drop every queued path of the caller (with the lease or as supervisor: everybody's) that
    has not started; the running one goes on."""

    client: ClientId = ANONYMOUS


class ResetPose(msgspec.Struct, frozen=True, tag="reset-pose", tag_field="type", forbid_unknown_fields=True):
    """Set the global pose back to (0, 0, 0) (refused while another holds the lease)."""

    client: ClientId = ANONYMOUS


ControlRequest = Pause | Resume | Cancel | Clear | ResetPose


class Done(msgspec.Struct, frozen=True, tag="done", tag_field="type", forbid_unknown_fields=True):
    state: MotionState
    affected: list[str] = []
    """Command ids the request acted on (cancelled or cleared)."""


ControlReply = Done | Rejected


class CurrentFigure(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    command_id: str
    figure_index: NonNegativeInt
    figure: Figure
    client: str = ANONYMOUS
    """Who submitted the path."""


STATE_PAGE = 10
"""Queued paths a state query lists unless it asks for another page (`StateRequest`)."""
STATE_PAGE_MAX = 100
STATE_OFFSET_MAX = 2**31 - 1
"""The largest queue offset a state query may ask for: more paths than any queue holds, and an
index every platform's list takes (a larger one would fail in `islice`, not be refused)."""
STATE_FIGURES = 10
"""Figures listed of each queued path in a state reply; `figure_count` says how many it has."""


class StateRequest(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The payload of a state query (none: the first page): which page of the queue to list."""

    offset: Annotated[int, msgspec.Meta(ge=0, le=STATE_OFFSET_MAX)] = 0
    limit: Annotated[int, msgspec.Meta(ge=0, le=STATE_PAGE_MAX)] = STATE_PAGE


class QueuedPath(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    command_id: str
    figures: list[Figure]
    """The first `STATE_FIGURES` figures of the path."""
    figure_count: NonNegativeInt = 0
    """How many figures the path has."""
    client: str = ANONYMOUS
    """Who submitted the path."""


class DriveState(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    state: MotionState
    current: CurrentFigure | None
    queue: list[QueuedPath]
    """One page of the queued paths, from `queue_offset` (`StateRequest`; the first 10 by default)."""
    pose: Pose
    """Global pose: the local poses of every finished figure composed, plus the running one."""
    local_pose: Pose
    steerer_alive: bool = False
    rcx_alive: bool = False
    pose_uncertainty_cm: NonNegativeFloat = 0.0
    """How far the true pose may be from `pose` beyond odometry's own error: grows by the loss
    bound (services/drive_model/loss.py) each time the steerer is lost mid-figure, until the
    ticks it drove after its last odometry are counted from the RCX; `reset-pose` sets it to 0."""
    pose_uncertain: bool = False
    """The pose is not known exactly: the steerer was lost mid-figure, or the pose was restored from
    the journal after a restart of the drive-model (the robot may have moved meanwhile);
    `reset-pose` makes it known again."""
    queue_offset: NonNegativeInt = 0
    queued_paths: NonNegativeInt = 0
    """Paths waiting in the queue (all of them, not only the page)."""
    queued_figures: NonNegativeInt = 0
    """Figures waiting: the queued paths' and the rest of the running path's (the queue limit)."""
    queue_limit: NonNegativeInt = 0
    """The most figures that may wait; a submit beyond is Rejected ("queue full")."""
    lease: Lease | None = None
    """Who holds the lease on the robot (None: nobody; anyone may queue)."""
    estop: list[str] = []
    """The e-stop endpoints that are pressed or silent: they stop the robot."""
    stopped: bool = False
    """An e-stop is in effect: motion is refused until every endpoint has released it and a
    client resumes (it never ends by itself)."""


class MotionReport(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Published every time base while a figure runs (report 3.3.1)."""

    command_id: str
    figure_index: NonNegativeInt
    time_base: NonNegativeInt
    state: MotionState
    pose: Pose
    """Local pose, relative to the start of the figure."""
    global_pose: Pose
    lateral_error_cm: float
    """Signed distance from the ideal path (lejon_bus.figures.path_errors)."""
    directional_error_deg: float
    """Heading minus the ideal path's heading."""


EventKind = Literal["accepted", "started", "paused", "resumed", "finished", "cancelled", "failed"]
TERMINAL_EVENTS: frozenset[str] = frozenset({"finished", "cancelled", "failed"})


class MotionEvent(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """On `.../drive/event/<kind>`; `finished` is the 2006 report's MotionFinishedEvent."""

    kind: EventKind
    command_id: str
    figure_index: NonNegativeInt
    pose: Pose
    """Local pose of the figure at the event."""
    global_pose: Pose
    reason: str = ""
    seq: NonNegativeInt | None = None
    """`finished`: the RCX sample at which the steerer saw the target ticks (the `seq` of
    `rcx/truth`, to compare the odometric with the true end pose); None for the other kinds."""
    corrections: NonNegativeInt = 0
    """`finished`: MoveMentor's correction moves driven after the figure (report 3.3.1)."""
    residual: Pose | None = None
    """`finished`: the odometric end pose against the commanded one, in the commanded end's
    frame (along, across, heading); when it is outside MoveMentor's tolerance the reason says so."""
    client: str = ANONYMOUS
    """Who submitted the path."""


class StatusRequest(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """`drive/status`: where is the path with this id?"""

    command_id: CommandId


PathState = Literal["queued", "running", "ended", "unknown"]


class PathStatus(msgspec.Struct, frozen=True, tag="status", tag_field="type", forbid_unknown_fields=True):
    """The answer to a status query; `unknown`: never accepted, or ended and forgotten (the
    drive-model keeps the outcome of the last 10,000 ended paths, services/drive_model/history.py)."""

    command_id: str
    status: PathState
    figure_count: NonNegativeInt = 0
    terminal: list[MotionEvent] = []
    """The terminal events so far, in figure order."""
    queue_position: NonNegativeInt | None = None
    """`queued`: how many paths run before it."""
    client: str = ANONYMOUS
    """Who submitted the path."""


StatusReply = PathStatus | Rejected


LeaseReply = LeaseState | Rejected
"""The answer on `lease/request/<client>`: the lease after the request, or why not."""
