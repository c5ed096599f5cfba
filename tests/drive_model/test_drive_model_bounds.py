"""The drive-model core's bounds: atomic submits, the queue limit, a small paged state, outcomes kept
for retries and status queries; and, for any JSON at all, a submit is refused or accepted, never raises."""

from typing import Any

import msgspec
from hypothesis import given, settings
from hypothesis import strategies as st

from lejon_bus.codec import decode
from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.drive import (
    Accepted,
    Cancel,
    Clear,
    Done,
    MotionEvent,
    PathStatus,
    Rejected,
    StateRequest,
    StatusRequest,
    SubmitPath,
)
from schemas.figures import Curve, Rotate, Translate
from schemas.steer import SteeringFinished
from services.drive_model.core import QUEUE_LIMIT, DriveModelCore
from services.drive_model.history import PathBook

DIDI = load_profile("didi")
T10 = Translate(10.0)


def live(**kwargs: Any) -> DriveModelCore:
    core = DriveModelCore(DIDI, **kwargs)
    core.on_presence(steerer=True, rcx=True)
    return core


def finish(core: DriveModelCore, cid: str, idx: int) -> list[Any]:
    return core.on_finished(SteeringFinished(9, cid, idx, 9, Pose(10.0), WheelPair(12, 12)))


def test_a_path_with_one_bad_figure_changes_nothing() -> None:
    core = live()
    before = core.drive_state()
    reply, effects = core.submit(SubmitPath([T10, Rotate(90.0), Curve(1e308, 90.0)], "bad"))
    assert reply == Rejected(
        "figures[2].radius_cm",
        "must be from 5.25 to 27021.9 cm in magnitude (1 to 32767 ticks of the rotation counter, "
        "at most 10 turns), got 1e+308",
    )
    assert effects == [] and core.drive_state() == before
    assert core.status(StatusRequest("bad")) == PathStatus("bad", "unknown")
    reply, _ = core.submit(SubmitPath([T10], "good"))  # nothing left behind: the next path runs
    assert reply == Accepted("good", 0, 1) and core.drive_state().current is not None


def test_the_queue_limit_counts_waiting_figures_and_refuses_beyond() -> None:
    core = live(queue_limit=5)
    assert isinstance(core.submit(SubmitPath([T10, T10, T10], "a"))[0], Accepted)  # runs: 3 waiting
    assert isinstance(core.submit(SubmitPath([T10, T10], "b"))[0], Accepted)  # 5
    assert core.submit(SubmitPath([T10], "c")) == (
        Rejected("figures", "queue full: 5 figures wait, at most 5 may (retry later)"),
        [],
    )
    assert isinstance(core.submit(SubmitPath([T10, T10], "b"))[0], Accepted)  # a retry is no new work
    finish(core, "a", 0)  # one figure less
    assert isinstance(core.submit(SubmitPath([T10], "c"))[0], Accepted)
    assert core.drive_state().queued_figures == 5
    assert QUEUE_LIMIT == 10_000


def test_state_is_a_summary_and_one_page_of_the_queue() -> None:
    core = live()
    for i in range(30):
        core.submit(SubmitPath([T10] * 50, f"p{i}"))
    state = core.drive_state()
    assert (state.queued_paths, state.queued_figures, state.queue_limit) == (29, 1500, QUEUE_LIMIT)
    assert [p.command_id for p in state.queue] == [f"p{i}" for i in range(1, 11)]
    assert all(len(p.figures) == 10 and p.figure_count == 50 for p in state.queue)
    assert len(msgspec.json.encode(state)) < 10_000
    page = core.drive_state(StateRequest(offset=25, limit=100))
    assert page.queue_offset == 25 and [p.command_id for p in page.queue] == [f"p{i}" for i in range(26, 30)]


def test_cancel_all_of_a_full_queue_ends_every_figure_once() -> None:
    core = live()
    for i in range(QUEUE_LIMIT // 1000):
        assert isinstance(core.submit(SubmitPath([T10] * 1000, f"p{i}"))[0], Accepted)
    assert isinstance(core.submit(SubmitPath([T10], "one-more"))[0], Rejected)
    reply, effects = core.control(Cancel(all=True))
    assert isinstance(reply, Done) and len(reply.affected) == QUEUE_LIMIT // 1000
    ends = [e for e in effects if isinstance(e, MotionEvent) and e.kind == "cancelled"]
    assert len(ends) == QUEUE_LIMIT and len({(e.command_id, e.figure_index) for e in ends}) == QUEUE_LIMIT
    assert core.drive_state().queued_figures == 0


def test_status_and_a_retry_tell_the_outcome_of_an_ended_path() -> None:
    core = live()
    core.submit(SubmitPath([T10, T10], "a"))
    core.submit(SubmitPath([T10], "b"))
    core.submit(SubmitPath([T10], "c"))
    assert core.status(StatusRequest("a")) == PathStatus("a", "running", 2)
    assert core.status(StatusRequest("c")) == PathStatus("c", "queued", 1, [], 2)
    finish(core, "a", 0)
    finish(core, "a", 1)
    core.control(Clear())
    a, c = core.status(StatusRequest("a")), core.status(StatusRequest("c"))
    assert isinstance(a, PathStatus) and isinstance(c, PathStatus)
    assert (a.status, [e.kind for e in a.terminal]) == ("ended", ["finished", "finished"])
    assert (c.status, [(e.kind, e.reason) for e in c.terminal]) == ("ended", [("cancelled", "cleared")])
    assert core.status(StatusRequest("b")) == PathStatus("b", "running", 1)
    retry, effects = core.submit(SubmitPath([T10, T10], "a"))
    assert effects == [] and isinstance(retry, Accepted) and retry.terminal == a.terminal


def status_of(core: DriveModelCore, command_id: str) -> str:
    reply = core.status(StatusRequest(command_id))
    assert isinstance(reply, PathStatus)
    return reply.status


def test_the_history_forgets_the_oldest_ended_paths_by_figures_too() -> None:
    core = DriveModelCore(DIDI)
    core._known = PathBook(max_paths=100, max_figures=5)
    for cid in ("a", "b", "c"):
        core.submit(SubmitPath([T10, T10], cid))
    core.control(Clear())  # 6 figures ended: a is forgotten
    assert [status_of(core, c) for c in "abc"] == ["unknown", "ended", "ended"]


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=8),
    lambda inner: st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner, max_size=4),
    max_leaves=20,
)
figure_like = st.fixed_dictionaries(
    {"type": st.sampled_from(["translate", "rotate", "curve", "jump"])},
    optional={
        "distance_cm": json_values,
        "angle_deg": st.floats() | st.integers(),
        "radius_cm": st.floats() | st.integers(),
        "power": st.integers(-2, 10) | st.none(),
    },
)
submit_like = st.fixed_dictionaries(
    {"figures": st.lists(figure_like, max_size=5) | json_values},
    optional={"command_id": st.text(max_size=12) | json_values},
)


@settings(max_examples=500, deadline=None)
@given(st.one_of(submit_like, json_values))
def test_any_json_submit_is_refused_or_accepted_never_an_exception(data: object) -> None:
    core = live()
    payload = msgspec.json.encode(data) if not isinstance(data, float) else repr(data).encode()
    before = core.drive_state()
    try:
        request = decode(payload, SubmitPath)
    except InvalidInput:
        return  # refused by the codec, as the bus adapter does
    reply, effects = core.submit(request)
    if isinstance(reply, Rejected):
        assert reply.field and reply.rule and effects == [] and core.drive_state() == before
    else:
        assert reply.figure_count == len(request.figures) and effects
