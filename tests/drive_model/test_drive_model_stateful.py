"""The drive-model core's invariants, checked by machine (a hypothesis RuleBasedStateMachine).

Random valid paths of every figure type (goto too) and size down to the smallest, in both frames,
with some refused ones; finished legs ending on, a tick beside, or anywhere near their target;
odometry, stale messages, stalls, presence lost and back, pauses, resumes, cancels, clears,
reset-poses and restarts from the journal's content, in random order. After every step:

- every accepted figure has at most one terminal event (and exactly one once everything ended);
- `state` and `status` agree (the running path is `running`, the queue's paths `queued` in order,
  nothing runs when IDLE), and a figure runs on the steerer exactly when the drive-model says so;
- no handler raised (the core's guard counts what it caught: `internal_errors` stays 0);
- a refused request changes nothing (the state, every status, no effect).

The normal suite runs a small derandomised budget (a few seconds); `LEJON_STATEFUL_EXAMPLES` and
`LEJON_STATEFUL_STEPS` give the longer form (`benchmarks/soak.py --stateful N` runs it).
"""

from __future__ import annotations

import math
import os
from collections import Counter

import msgspec
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from lejon_bus.figures import relative, target_pose
from lejon_bus.kinematics import Constants
from lejon_bus.profile import load_profile
from lejon_bus.ranges import Ranges
from schemas.common import Pose, WheelPair
from schemas.drive import (
    TERMINAL_EVENTS,
    Accepted,
    Cancel,
    Clear,
    ControlRequest,
    MotionEvent,
    PathStatus,
    Pause,
    Rejected,
    ResetPose,
    Resume,
    StatusRequest,
    SubmitPath,
)
from schemas.figures import Curve, Figure, Goto, Rotate, Translate
from schemas.steer import SteerCancel, SteeringFinished, SteerOdometry, SteerSetup
from services.drive_model.core import RESTARTED, DriveModelCore, Effect
from services.drive_model.history import PathRecord

DIDI = load_profile("didi")
RANGES = Ranges.of(DIDI)
K = Constants.of(DIDI)
EXAMPLES = int(os.environ.get("LEJON_STATEFUL_EXAMPLES", "60"))
STEPS = int(os.environ.get("LEJON_STATEFUL_STEPS", "40"))
LONG = "LEJON_STATEFUL_EXAMPLES" in os.environ


def _sizes(low: float, high: float) -> st.SearchStrategy[float]:
    """Magnitudes from the smallest a client may ask to a few hundred, the edges often."""
    return st.one_of(st.sampled_from([low, low * 1.0001, 2 * low, 5 * low]), st.floats(low, high))


def _signed(magnitude: st.SearchStrategy[float]) -> st.SearchStrategy[float]:
    return st.tuples(magnitude, st.booleans()).map(lambda t: -t[0] if t[1] else t[0])


power = st.one_of(st.none(), st.integers(DIDI.power_min, DIDI.power_max))
correct = st.sampled_from([None, None, True, False])
translate = st.builds(Translate, _signed(_sizes(RANGES.distance_cm[0], 400.0)), power=power, correct=correct)
rotate = st.builds(Rotate, _signed(_sizes(RANGES.rotate_deg[0], 720.0)), power=power, correct=correct)


def _curve(radius: float, angle: float, p: int | None, c: bool | None) -> Curve:
    """The angle raised to the smallest whose outer wheel drives a tick, if it was below."""
    least = math.degrees(0.5 / ((radius + DIDI.axle_cm / 2.0) * K.tpc)) * 1.0001
    return Curve(radius, math.copysign(max(abs(angle), least), angle), p, c)


curve = st.builds(_curve, _sizes(RANGES.radius_cm[0], 300.0), _signed(st.floats(0.01, 400.0)), power, correct)
goto = st.builds(
    Goto,
    st.floats(-200.0, 200.0),
    st.floats(-200.0, 200.0),
    st.one_of(st.none(), st.floats(-180.0, 180.0)),
    power=power,
)
figure = st.one_of(rotate, rotate, translate, curve, goto)  # small rotations wedged it once
small = st.sampled_from([Rotate(5.0), Rotate(-5.0), Rotate(4.5), Translate(0.5), Curve(5.25, 5.0)])
REFUSED: list[Figure] = [Rotate(1.0), Translate(0.1), Curve(2.0, 90.0), Rotate(5.0, power=99)]
"""Below the ranges, a radius below l/2, a power beyond the profile's levels."""
refused = st.sampled_from(REFUSED)
IDS = [None, None, "a", "b", "c", "d"]


class DriveModelMachine(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.core = DriveModelCore(DIDI)
        self.alive = (False, False)
        self.accepted: dict[str, Accepted] = {}
        self.events: list[MotionEvent] = []
        self.on_steerer: SteerSetup | None = None
        """The leg the steerer was set up for and drives (until cancelled or finished)."""
        self.journal: dict[str, PathRecord] = {}
        """What the journal holds: each accepted path, with the terminal events published."""

    # -- the world around the core -------------------------------------------------------------

    def apply(self, effects: list[Effect]) -> None:
        for effect in effects:
            if isinstance(effect, SteerSetup):
                self.on_steerer = effect
            elif isinstance(effect, SteerCancel) and self.on_steerer is not None:
                if (self.on_steerer.command_id, self.on_steerer.figure_index) == (
                    effect.command_id,
                    effect.figure_index,
                ):
                    self.on_steerer = None
            elif isinstance(effect, MotionEvent):
                self.events.append(effect)
                if effect.kind == "accepted":
                    path = self.core.path(effect.command_id)
                    assert path is not None
                    self.journal[effect.command_id] = PathRecord(
                        path.command_id, path.figures, path.accepted, frame=path.frame
                    )
                elif effect.kind in TERMINAL_EVENTS:
                    self.journal[effect.command_id].terminal.setdefault(effect.figure_index, effect)

    def snapshot(self) -> tuple[object, ...]:
        statuses = [self.core.status(StatusRequest(cid)) for cid in sorted(self.accepted)]
        return (self.core.drive_state(), statuses, self.core.issued)

    def refused_changes_nothing(self, before: tuple[object, ...], effects: list[Effect]) -> None:
        assert effects == []
        assert self.snapshot() == before

    # -- clients -------------------------------------------------------------------------------

    @rule(
        figures=st.lists(st.one_of(figure, figure, small), min_size=1, max_size=6),
        command_id=st.sampled_from(IDS),
        frame=st.sampled_from(["path", "path", "figure"]),
    )
    def submit(self, figures: list[Figure], command_id: str | None, frame: str) -> None:
        request = msgspec.structs.replace(SubmitPath(figures, command_id), frame=frame)
        before = self.snapshot()
        reply, effects = self.core.submit(request)
        if isinstance(reply, Rejected):
            self.refused_changes_nothing(before, effects)
            return
        first = self.accepted.setdefault(reply.command_id, reply)
        assert msgspec.structs.replace(reply, terminal=[]) == msgspec.structs.replace(first, terminal=[])
        self.apply(effects)

    @rule(figures=st.builds(lambda bad, rest, at: [*rest[:at], bad, *rest[at:]], refused,
                            st.lists(figure, max_size=2), st.integers(0, 2)))  # fmt: skip
    def submit_refused(self, figures: list[Figure]) -> None:
        before = self.snapshot()
        reply, effects = self.core.submit(SubmitPath(figures))
        assert isinstance(reply, Rejected) and reply.field.startswith("figures[")
        self.refused_changes_nothing(before, effects)

    @rule(name=st.sampled_from(["pause", "resume", "clear", "reset", "all", "a", "b", "c", "nobody"]))
    def control(self, name: str) -> None:
        simple: dict[str, ControlRequest] = {
            "pause": Pause(),
            "resume": Resume(),
            "clear": Clear(),
            "reset": ResetPose(),
            "all": Cancel(all=True),
        }
        request = simple.get(name) or Cancel(name)
        before = self.snapshot()
        reply, effects = self.core.control(request)
        if isinstance(reply, Rejected):
            self.refused_changes_nothing(before, effects)
        self.apply(effects)

    # -- the steerer ----------------------------------------------------------------------------

    @precondition(lambda self: self.on_steerer is not None)
    @rule(
        error=st.sampled_from(["exact", "tick over", "tick short", "near"]),
        near=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0), st.floats(-12.0, 12.0)),
    )
    def finished(self, error: str, near: tuple[float, float, float]) -> None:
        setup = self.on_steerer
        assert setup is not None and setup.params.reference is not None
        ref = setup.params.reference
        primitive: Translate | Rotate | Curve
        if ref.kind == "translate":
            primitive = Translate(ref.size)
        elif ref.kind == "rotate":
            primitive = Rotate(ref.size)
        else:
            primitive = Curve(ref.size, ref.angle_deg)
        local = relative(ref.start, target_pose(primitive))  # where the leg ends, from its real start
        dx, dy, dtheta = {
            "exact": (0.0, 0.0, 0.0),
            "tick over": (K.q_s_cm, 0.0, K.q_theta_rotate_deg),
            "tick short": (-K.q_s_cm, 0.0, -K.q_theta_rotate_deg),
            "near": near,
        }[error]
        pose = Pose(local.x_cm + dx, local.y_cm + dy, local.theta_deg + dtheta)
        self.on_steerer = None  # it ended there: the steerer is idle
        message = SteeringFinished(7, setup.command_id, setup.figure_index, 12, pose, WheelPair(9, 9))
        self.apply(self.core.on_finished(message))

    @rule(x=st.floats(-50.0, 50.0), stale=st.booleans())
    def odometry(self, x: float, stale: bool) -> None:
        running = self.on_steerer
        cid, idx = (
            ("someone-else", 3) if stale or running is None else (running.command_id, running.figure_index)
        )
        message = SteerOdometry(5, cid, idx, 4, Pose(x), WheelPair(1, 1), 0.0)
        self.apply(self.core.on_odometry(message))

    @rule(command_id=st.sampled_from(["a", "b", "cmd-1", "cmd-2"]), index=st.integers(0, 3))
    def stale_finished(self, command_id: str, index: int) -> None:
        if self.on_steerer is not None and (command_id, index) == (
            self.on_steerer.command_id,
            self.on_steerer.figure_index,
        ):
            return
        before = self.snapshot()
        effects = self.core.on_finished(SteeringFinished(1, command_id, index, 1, Pose(3.0), WheelPair(1, 1)))
        assert effects == [] and self.snapshot() == before

    # -- faults and lifetime --------------------------------------------------------------------

    @rule(steerer=st.booleans(), rcx=st.booleans())
    def presence(self, steerer: bool, rcx: bool) -> None:
        self.alive = (steerer, rcx)
        if not steerer:
            self.on_steerer = None  # a lost steerer drives nothing
        self.apply(self.core.on_presence(steerer=steerer, rcx=rcx))

    @rule()
    def stalled(self) -> None:
        self.apply(self.core.on_stalled("stalled: the wheels did not move"))

    @rule(keeps_driving=st.booleans())
    def restart(self, keeps_driving: bool) -> None:
        """The drive-model crashes and comes back from its journal; the steerer may drive on."""
        issued, base = self.core.issued, self.core.base_pose
        if not keeps_driving:
            self.on_steerer = None  # it saw the drive-model's token go and stopped
        self.core = DriveModelCore(DIDI)
        paths = [
            PathRecord(p.command_id, p.figures, p.accepted, dict(p.terminal), p.frame)
            for p in self.journal.values()
        ]
        restored = self.core.restore(issued, base, paths)
        assert all(e.kind == "failed" and e.reason == RESTARTED for e in restored)
        self.apply(restored)
        self.apply(self.core.on_presence(steerer=self.alive[0], rcx=self.alive[1]))
        if self.on_steerer is not None:  # its odometry reaches the new drive-model: cancelled
            running = self.on_steerer
            self.odometry(0.0, stale=False)
            assert self.on_steerer is None, f"{running} runs on unsupervised"

    # -- invariants -----------------------------------------------------------------------------

    @invariant()
    def no_handler_raised(self) -> None:
        assert self.core.internal_errors == 0, self.core.last_error

    @invariant()
    def at_most_one_terminal_event_per_figure(self) -> None:
        terminal = Counter((e.command_id, e.figure_index) for e in self.events if e.kind in TERMINAL_EVENTS)
        assert all(n == 1 for n in terminal.values()), [k for k, n in terminal.items() if n > 1]

    @invariant()
    def state_and_status_agree(self) -> None:
        state = self.core.drive_state()
        running = [
            cid
            for cid in self.journal
            if isinstance(status := self.core.status(StatusRequest(cid)), PathStatus)
            and status.status == "running"
        ]
        if state.state == "IDLE":
            assert state.current is None and running == [], (state, running)
        else:
            assert state.current is not None and running == [state.current.command_id]
        for position, queued in enumerate(state.queue):
            status = self.core.status(StatusRequest(queued.command_id))
            assert isinstance(status, PathStatus) and status.status == "queued"
            assert status.queue_position == position + (state.current is not None)
        for cid, path in self.journal.items():
            status = self.core.status(StatusRequest(cid))
            assert isinstance(status, PathStatus)
            assert (status.status == "ended") == (len(path.terminal) == len(path.figures)), (cid, status)

    @invariant()
    def a_figure_runs_on_the_steerer_exactly_when_the_drive_model_says(self) -> None:
        state = self.core.drive_state()
        if state.state in ("MOVING", "PAUSED"):
            assert state.current is not None and self.on_steerer is not None
            assert (self.on_steerer.command_id, self.on_steerer.figure_index) == (
                state.current.command_id,
                state.current.figure_index,
            )

    def teardown(self) -> None:
        """Everything left ends: the services come back, the legs finish, the daemon stops."""
        self.presence(True, True)
        if self.core.drive_state().state == "PAUSED":
            self.apply(self.core.control(Resume())[1])
        for _ in range(20_000):  # bounded: each figure ends after its legs and MoveMentor's moves
            if self.on_steerer is None:
                break
            self.finished("exact", (0.0, 0.0, 0.0))
        assert self.core.drive_state().state == "IDLE" and self.core.drive_state().queue == []
        self.apply(self.core.shutdown("end of the run"))
        self.no_handler_raised()
        terminal = Counter((e.command_id, e.figure_index) for e in self.events if e.kind in TERMINAL_EVENTS)
        expected = {(cid, i) for cid, p in self.journal.items() for i in range(len(p.figures))}
        assert set(terminal) == expected and set(terminal.values()) <= {1}


DriveModelMachine.TestCase.settings = settings(
    max_examples=EXAMPLES,
    stateful_step_count=STEPS,
    derandomize=not LONG,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
TestDriveModelMachine = DriveModelMachine.TestCase
