"""The drive-model's book of paths: the active ones, and the outcomes of ended ones for a while.

A retried submit of a path that has ended, or a status query for its id, is answered from here
with its terminal events, long after those events went by on the bus. The ended paths are kept
in the order they ended and the oldest are forgotten beyond `HISTORY_PATHS` paths or
`HISTORY_FIGURES` figures, whichever comes first; an active path (queued or running) is never
forgotten, and the queue limit bounds how many there are.
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

from lejon_bus.figures import ORIGIN
from lejon_bus.navigation import PathNavigator
from schemas.common import Pose
from schemas.drive import TERMINAL_EVENTS, Accepted, MotionEvent
from schemas.figures import Figure, Frame

HISTORY_PATHS = 10_000
"""Ended paths whose outcome is kept (by command id), the oldest forgotten first."""
HISTORY_FIGURES = 100_000
"""...and at most this many figures of them (a path holds up to 1,000)."""


@dataclass(eq=False)
class PathRecord:
    """One accepted path and the terminal events of its figures so far."""

    command_id: str
    figures: list[Figure]
    accepted: Accepted
    terminal: dict[int, MotionEvent] = field(default_factory=dict)
    frame: Frame = "path"
    navigator: PathNavigator | None = None
    """Made when the path starts: its frame's origin is where the robot then is."""
    figure_local: Pose = ORIGIN
    """The running figure's legs so far, composed: its odometric pose relative to its start."""
    figure_time_base: int = 0
    """Time bases of the running figure's legs so far: a report counts from the figure's start."""
    client: str = ""
    """Who submitted it (SubmitPath.client): its events, state and status name them."""
    end_after: int | None = None
    """Its figures after this one are cancelled (a lapsed lease whose holder chose `finish`)."""

    @property
    def ended(self) -> bool:
        return len(self.terminal) >= len(self.figures)

    def outcome(self) -> list[MotionEvent]:
        """The terminal events so far, in figure order."""
        return [self.terminal[i] for i in sorted(self.terminal)]


class PathBook:
    """Paths by command id; `record` each event so that ended paths are kept within the bounds."""

    def __init__(self, max_paths: int = HISTORY_PATHS, max_figures: int = HISTORY_FIGURES) -> None:
        self.max_paths = max_paths
        self.max_figures = max_figures
        self._paths: dict[str, PathRecord] = {}
        self._ended: OrderedDict[str, None] = OrderedDict()
        self._ended_figures = 0

    def __contains__(self, command_id: str) -> bool:
        return command_id in self._paths

    def __len__(self) -> int:
        return len(self._paths)

    def get(self, command_id: str) -> PathRecord | None:
        return self._paths.get(command_id)

    def add(self, path: PathRecord) -> None:
        """A newly accepted path, or one restored from the journal (which may have ended)."""
        self._paths[path.command_id] = path
        if path.ended:
            self._ended_now(path)

    def paths(self) -> list[PathRecord]:
        """Every path known, in the order they were added."""
        return list(self._paths.values())

    def record(self, event: MotionEvent) -> None:
        """Keep a terminal event; once its path has ended, forget the oldest ended beyond the bounds."""
        path = self._paths.get(event.command_id)
        if path is None or event.kind not in TERMINAL_EVENTS or path.ended:
            return
        path.terminal.setdefault(event.figure_index, event)
        if path.ended:
            self._ended_now(path)

    def _ended_now(self, path: PathRecord) -> None:
        self._ended[path.command_id] = None
        self._ended_figures += len(path.figures)
        while self._ended and (len(self._ended) > self.max_paths or self._ended_figures > self.max_figures):
            oldest, _ = self._ended.popitem(last=False)
            self._ended_figures -= len(self._paths.pop(oldest).figures)
