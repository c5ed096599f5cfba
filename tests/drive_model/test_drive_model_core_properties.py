"""Property: under any sequence of requests, steerer messages and presence changes, every figure of
every accepted path ends with exactly one terminal event, and paths start in FIFO order, unmixed."""

from collections import Counter

import msgspec
from hypothesis import given, settings
from hypothesis import strategies as st

from lejon_bus.profile import load_profile
from schemas.common import Pose, WheelPair
from schemas.drive import (
    TERMINAL_EVENTS,
    Accepted,
    Cancel,
    Clear,
    ControlRequest,
    MotionEvent,
    Pause,
    ResetPose,
    Resume,
    SubmitPath,
)
from schemas.figures import Curve, Figure, Rotate, Translate
from schemas.steer import SteerCancel, SteeringFinished, SteerOdometry, SteerSetup
from services.drive_model.core import DriveModelCore, Effect

DIDI = load_profile("didi")
CONTENTS: list[list[Figure]] = [
    [Translate(50.0)],
    [Rotate(90.0), Translate(20.0)],
    [Curve(30.0, -45.0), Rotate(-30.0), Translate(10.0)],
    [Curve(2.0, 90.0)],  # refused: radius below l/2
]
IDS = [None, "a", "b", "c"]

operation = st.one_of(
    st.tuples(st.just("submit"), st.sampled_from(IDS), st.integers(0, len(CONTENTS) - 1)),
    st.tuples(st.just("finish")),
    st.tuples(st.just("odometry")),
    st.tuples(
        st.just("control"), st.sampled_from(["pause", "resume", "clear", "reset", "all", "a", "b", "x"])
    ),
    st.tuples(st.just("presence"), st.booleans(), st.booleans()),
)


class Steerer:
    """Just enough of the steerer: which figure it was set up for, until cancelled or finished."""

    def __init__(self) -> None:
        self.running: tuple[str, int] | None = None

    def see(self, effects: list[Effect]) -> None:
        for effect in effects:
            if isinstance(effect, SteerSetup):
                self.running = (effect.command_id, effect.figure_index)
            elif isinstance(effect, SteerCancel) and self.running == (effect.command_id, effect.figure_index):
                self.running = None


def control(name: str) -> ControlRequest:
    simple: dict[str, ControlRequest] = {
        "pause": Pause(),
        "resume": Resume(),
        "clear": Clear(),
        "reset": ResetPose(),
        "all": Cancel(all=True),
    }
    return simple.get(name) or Cancel(name)


@settings(max_examples=300, deadline=None)
@given(st.lists(operation, max_size=40))
def test_every_figure_ends_once_and_paths_never_interleave(ops: list[tuple[object, ...]]) -> None:
    core, steerer = DriveModelCore(DIDI), Steerer()
    accepted: dict[str, Accepted] = {}
    effects: list[Effect] = []

    def apply(out: list[Effect]) -> None:
        steerer.see(out)
        effects.extend(out)

    def finish() -> None:
        if steerer.running is not None:
            cid, idx = steerer.running
            steerer.running = None
            apply(core.on_finished(SteeringFinished(9, cid, idx, 9, Pose(1.0, 0.0, 5.0), WheelPair(3, 3))))

    for op in ops:
        if op[0] == "submit":
            cid, content = op[1], op[2]
            assert cid is None or isinstance(cid, str)
            assert isinstance(content, int)
            reply, out = core.submit(SubmitPath(CONTENTS[content], cid))
            if isinstance(reply, Accepted):
                first = accepted.setdefault(reply.command_id, reply)
                assert msgspec.structs.replace(reply, terminal=[]) == first  # a retry: the first reply
                so_far = {
                    (e.command_id, e.figure_index): e
                    for e in effects
                    if isinstance(e, MotionEvent) and e.kind in TERMINAL_EVENTS
                }
                ended = [
                    so_far[reply.command_id, i]
                    for i in range(reply.figure_count)
                    if (reply.command_id, i) in so_far
                ]
                assert reply.terminal == ended  # ...with the outcome so far
            apply(out)
        elif op[0] == "finish":
            finish()
        elif op[0] == "odometry" and steerer.running is not None:
            cid, idx = steerer.running
            apply(core.on_odometry(SteerOdometry(1, cid, idx, 1, Pose(0.5), WheelPair(1, 1), 0.0)))
        elif op[0] == "control":
            assert isinstance(op[1], str)
            apply(core.control(control(op[1]))[1])
        elif op[0] == "presence":
            assert isinstance(op[1], bool) and isinstance(op[2], bool)
            apply(core.on_presence(steerer=op[1], rcx=op[2]))
    # let everything left drain, then stop
    apply(core.on_presence(steerer=True, rcx=True))
    if core.drive_state().state == "PAUSED":
        apply(core.control(Resume())[1])
    for _ in range(200):
        if core.drive_state().state == "IDLE" and not core.drive_state().queue:
            break
        finish()
    apply(core.shutdown("end of test"))

    events = [e for e in effects if isinstance(e, MotionEvent)]
    terminal = Counter((e.command_id, e.figure_index) for e in events if e.kind in TERMINAL_EVENTS)
    expected = {(cid, i) for cid, a in accepted.items() for i in range(a.figure_count)}
    assert set(terminal) == expected
    assert all(n == 1 for n in terminal.values()), terminal
    assert [e.command_id for e in events if e.kind == "accepted"] == list(accepted)

    started = [(e.command_id, e.figure_index) for e in events if e.kind == "started"]
    order = [cid for i, (cid, _) in enumerate(started) if i == 0 or started[i - 1][0] != cid]
    assert len(order) == len(set(order)), f"a path started again after another one: {started}"
    assert order == [cid for cid in accepted if cid in order], "paths started out of FIFO order"
    for cid in order:
        assert [i for c, i in started if c == cid] == list(range(len([c for c, _ in started if c == cid])))
