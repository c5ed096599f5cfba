"""The motion state machine of the DriveModel (report 3.1, 3.3.3, figs. 1.5 and 3.4).

Pure: a transition table and a function; the service keeps the state.
"""

from __future__ import annotations

from enum import StrEnum


class State(StrEnum):
    IDLE = "IDLE"
    """Waiting for a command."""
    SETUP = "SETUP"
    """A figure is being prepared (steering parameters computed, steerer set up)."""
    MOVING = "MOVING"
    PAUSED = "PAUSED"


class Action(StrEnum):
    SETUP = "setup"
    """Use case "set up a motion": pre IDLE, post SETUP."""
    START = "start"
    """"start a motion": pre SETUP, post MOVING."""
    PAUSE = "pause"
    """"pause a motion": pre MOVING, post PAUSED (motors float, controller frozen)."""
    RESUME = "resume"
    """"resume a motion": pre PAUSED, post MOVING."""
    CANCEL = "cancel"
    """"cancel a motion": pre SETUP, MOVING or PAUSED, post IDLE; cannot be restarted."""
    FINISH = "finish"
    """SteeringFinishedEvent: pre MOVING, post IDLE (the figure reached its target ticks)."""
    FAIL = "fail"
    """The figure cannot go on (steerer or RCX gone): pre SETUP, MOVING or PAUSED, post IDLE."""
    REPORT = "report"
    """"get a motion report": allowed in every state, changes nothing."""


TRANSITIONS: dict[tuple[State, Action], State] = {
    (State.IDLE, Action.SETUP): State.SETUP,
    (State.SETUP, Action.START): State.MOVING,
    (State.MOVING, Action.PAUSE): State.PAUSED,
    (State.PAUSED, Action.RESUME): State.MOVING,
    (State.MOVING, Action.FINISH): State.IDLE,
    **{(s, Action.CANCEL): State.IDLE for s in (State.SETUP, State.MOVING, State.PAUSED)},
    **{(s, Action.FAIL): State.IDLE for s in (State.SETUP, State.MOVING, State.PAUSED)},
    **{(s, Action.REPORT): s for s in State},
}


class TransitionError(Exception):
    """An action that the current state does not allow."""

    def __init__(self, state: State, action: Action) -> None:
        allowed = sorted(a.value for (s, a) in TRANSITIONS if s is state)
        super().__init__(f"cannot {action.value} in state {state.value} (allowed: {', '.join(allowed)})")
        self.state = state
        self.action = action


def next_state(state: State, action: Action) -> State:
    """The state after `action`, or TransitionError if the 2006 report's precondition does not hold."""
    try:
        return TRANSITIONS[(state, action)]
    except KeyError:
        raise TransitionError(state, action) from None
