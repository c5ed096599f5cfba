"""The DriveModel's motion state machine against the 2006 report's use cases (3.1) and states (3.3.3)."""

import pytest
from hypothesis import given
from hypothesis import strategies as st

from services.drive_model.state_machine import Action, State, TransitionError, next_state

# The 2006 report's pre- and postconditions, written out once more by hand from chapter 3.1.
EXPECTED = {
    (State.IDLE, Action.SETUP): State.SETUP,  # set up a motion: nothing running, paused or set up
    (State.SETUP, Action.START): State.MOVING,  # start a motion: a command was set up
    (State.MOVING, Action.PAUSE): State.PAUSED,  # pause a motion: a figure is running
    (State.PAUSED, Action.RESUME): State.MOVING,  # resume a motion: a figure is paused
    (State.SETUP, Action.CANCEL): State.IDLE,  # cancel: running, paused or set up
    (State.MOVING, Action.CANCEL): State.IDLE,
    (State.PAUSED, Action.CANCEL): State.IDLE,
    (State.MOVING, Action.FINISH): State.IDLE,  # SteeringFinishedEvent
    (State.SETUP, Action.FAIL): State.IDLE,
    (State.MOVING, Action.FAIL): State.IDLE,
    (State.PAUSED, Action.FAIL): State.IDLE,
}


@pytest.mark.parametrize("action", list(Action))
@pytest.mark.parametrize("state", list(State))
def test_every_state_action_pair(state: State, action: Action) -> None:
    if action is Action.REPORT:  # get a motion report: any state, no change
        assert next_state(state, action) is state
    elif (state, action) in EXPECTED:
        assert next_state(state, action) is EXPECTED[(state, action)]
    else:
        with pytest.raises(TransitionError) as caught:
            next_state(state, action)
        assert caught.value.state is state and caught.value.action is action
        assert f"cannot {action.value} in state {state.value}" in str(caught.value)


def expected_after(state: State, action: Action) -> State | None:
    """The hand-written table's answer: the next state, or None where the seed refuses."""
    return state if action is Action.REPORT else EXPECTED.get((state, action))


@given(st.lists(st.sampled_from(list(Action)), max_size=40))
def test_any_sequence_ends_where_the_seeds_use_cases_lead(actions: list[Action]) -> None:
    state = State.IDLE
    for action in actions:
        expected = expected_after(state, action)
        if expected is None:
            with pytest.raises(TransitionError):
                next_state(state, action)
            continue  # refused: the state is unchanged
        state = next_state(state, action)
        assert state is expected


def test_the_error_lists_what_is_allowed() -> None:
    with pytest.raises(TransitionError, match=r"cannot pause in state IDLE \(allowed: report, setup\)"):
        next_state(State.IDLE, Action.PAUSE)
