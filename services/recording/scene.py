"""What Foxglove shows of a robot, derived from its bus messages: the poses (odometric, true, the
commanded target of each leg) as `foxglove.PoseInFrame`, each robot's frames as
`foxglove.FrameTransform`, and its tracks as `foxglove.SceneUpdate` line segments, so that a
recording opened in Foxglove (or `lejon foxglove` live) shows the robots moving on a plane with no
setup. Pure: the caller gives each message and its bus time and publishes or writes what comes out.

The messages are the foxglove-sdk's own classes, encoded by it (protobuf, its schemas'
FileDescriptorSets): Foxglove decodes them natively. Units: lejON's cm and degrees become metres
and a quaternion about z; frame `world` is the plane the robots start on (each robot at its
origin heading along x), `<robot>/odometry` and `<robot>/true` follow the robot.

| topic | schema | from |
| --- | --- | --- |
| `/<robot>/pose/odometry` | foxglove.PoseInFrame | `drive/report`, `drive/event/*`: the global pose |
| `/<robot>/pose/true` | foxglove.PoseInFrame | `rcx/truth` (simulator only) |
| `/<robot>/pose/target` | foxglove.PoseInFrame | `steer/command` setup: where the leg is steered to |
| `/tf` | foxglove.FrameTransform | world → `<robot>/odometry`, world → `<robot>/true` |
| `/<robot>/tracks` | foxglove.SceneUpdate | a segment per pose: odometric blue, true green, target orange |
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import msgspec
from foxglove import Schema
from foxglove.messages import (
    Color,
    FrameTransform,
    LinePrimitive,
    Point3,
    Pose,
    PoseInFrame,
    Quaternion,
    SceneEntity,
    SceneUpdate,
    Timestamp,
    Vector3,
)

from lejon_bus.figures import Primitive, compose, relative, target_pose
from schemas.common import Pose as LejonPose
from schemas.drive import TERMINAL_EVENTS, MotionEvent, MotionReport
from schemas.figures import Curve, Rotate, Translate
from schemas.rcx import TruthPose
from schemas.steer import LegReference, SteerCommand, SteerSetup
from services.recording.channels import robot_of

WORLD = "world"
MESSAGE_ENCODING = "protobuf"
CM_PER_M = 100.0
TRACK_THICKNESS_M = 0.01
COLORS = {
    "odometry": Color(r=0.2, g=0.4, b=1.0, a=1.0),
    "true": Color(r=0.1, g=0.8, b=0.2, a=1.0),
    "target": Color(r=1.0, g=0.6, b=0.0, a=1.0),
}
SCHEMAS: dict[str, Schema] = {
    "foxglove.PoseInFrame": PoseInFrame.get_schema(),
    "foxglove.FrameTransform": FrameTransform.get_schema(),
    "foxglove.SceneUpdate": SceneUpdate.get_schema(),
}


@dataclass(frozen=True)
class Derived:
    """One Foxglove message: its topic, its schema's name (a key of SCHEMAS) and its bytes."""

    topic: str
    schema: str
    data: bytes


@dataclass
class _Robot:
    odometry: LejonPose | None = None
    true: LejonPose | None = None
    target: LejonPose | None = None
    segments: int = 0
    starts: dict[tuple[str, int], LejonPose] = field(default_factory=dict)
    """Figures whose `started` event came before their first set-up: the pose each started at."""
    pending: dict[tuple[str, int], LejonPose] = field(default_factory=dict)
    """Figures whose first set-up came before their `started` event: the first leg's end."""
    begun: set[tuple[str, int]] = field(default_factory=set)
    """Running figures whose first set-up has been seen (each is forgotten when it ends)."""


@dataclass
class Scene:
    """Feed it every bus message in order (`feed`); it returns what Foxglove should be shown."""

    robots: dict[str, _Robot] = field(default_factory=dict)

    def feed(self, key: str, payload: bytes, log_time_ns: int) -> list[Derived]:
        robot = robot_of(key)
        suffix = key.split("/", 2)[2] if robot else ""
        state = self.robots.setdefault(robot, _Robot()) if robot else None
        try:
            if state is None:
                return []
            if suffix == "drive/report":
                pose = msgspec.json.decode(payload, type=MotionReport).global_pose
                return self._pose(robot, state, "odometry", pose, log_time_ns)
            if suffix.startswith("drive/event/"):
                event = msgspec.json.decode(payload, type=MotionEvent)
                out = self._pose(robot, state, "odometry", event.global_pose, log_time_ns)
                figure = (event.command_id, event.figure_index)
                if event.kind == "started":
                    leg = state.pending.pop(figure, None)
                    if leg is None:
                        state.starts[figure] = event.global_pose
                    else:
                        goal = compose(event.global_pose, leg)
                        out += self._pose(robot, state, "target", goal, log_time_ns)
                elif event.kind in TERMINAL_EVENTS:  # what is kept of a figure ends with it
                    state.starts.pop(figure, None)
                    state.begun.discard(figure)
                return out
            if suffix == "rcx/truth":
                pose = msgspec.json.decode(payload, type=TruthPose).pose
                return self._pose(robot, state, "true", pose, log_time_ns)
            if suffix == "steer/command":
                command = msgspec.json.decode(payload, type=SteerCommand)
                if isinstance(command, SteerSetup) and command.params.reference is not None:
                    return self._setup(robot, state, command, log_time_ns)
        except msgspec.DecodeError:
            return []
        return []

    def _setup(self, robot: str, state: _Robot, command: SteerSetup, t_ns: int) -> list[Derived]:
        """A leg's target: a figure's first leg from the pose its `started` event gives (a daemon
        puts its events from another thread than its set-ups, so the previous figure's last pose
        may come after this set-up, seen under load: held until the event comes); a later leg
        from the pose last seen. A figure still held when another set-up comes is shown from the
        pose last seen (its `started` event was not recorded)."""
        assert command.params.reference is not None
        out: list[Derived] = []
        for held, leg in list(state.pending.items()):
            del state.pending[held]
            out += self._pose(robot, state, "target", compose(state.odometry or LejonPose(), leg), t_ns)
        figure = (command.command_id, command.figure_index)
        leg = leg_end(command.params.reference)
        if figure not in state.begun:
            state.begun.add(figure)
            start = state.starts.pop(figure, None)
            if start is None:
                state.pending[figure] = leg
                return out
            return out + self._pose(robot, state, "target", compose(start, leg), t_ns)
        return out + self._pose(robot, state, "target", compose(state.odometry or LejonPose(), leg), t_ns)

    def _pose(self, robot: str, state: _Robot, kind: str, pose: LejonPose, t_ns: int) -> list[Derived]:
        stamp = timestamp(t_ns)
        out = [Derived(f"/{robot}/pose/{kind}", "foxglove.PoseInFrame", pose_in_frame(pose, stamp).encode())]
        if kind != "target":
            transform = FrameTransform(
                timestamp=stamp,
                parent_frame_id=WORLD,
                child_frame_id=f"{robot}/{kind}",
                translation=Vector3(x=pose.x_cm / CM_PER_M, y=pose.y_cm / CM_PER_M, z=0.0),
                rotation=quaternion(pose.theta_deg),
            )
            out.append(Derived("/tf", "foxglove.FrameTransform", transform.encode()))
        last: LejonPose | None = getattr(state, kind)
        setattr(state, kind, pose)
        if last is not None and (last.x_cm, last.y_cm) != (pose.x_cm, pose.y_cm):
            state.segments += 1
            line = LinePrimitive(
                thickness=TRACK_THICKNESS_M,
                points=[point(last), point(pose)],
                color=COLORS[kind],
            )
            entity = SceneEntity(timestamp=stamp, frame_id=WORLD, id=f"{kind}-{state.segments}", lines=[line])
            out.append(
                Derived(f"/{robot}/tracks", "foxglove.SceneUpdate", SceneUpdate(entities=[entity]).encode())
            )
        return out


def leg_end(reference: LegReference) -> LejonPose:
    """Where a leg is steered to, seen from the robot (`reference.start` is the robot in the leg's
    commanded frame, whose end pose is the figure's target)."""
    figure: Primitive
    if reference.kind == "translate":
        figure = Translate(reference.size)
    elif reference.kind == "rotate":
        figure = Rotate(reference.size)
    else:
        figure = Curve(reference.size, reference.angle_deg)
    return relative(reference.start, target_pose(figure))


def timestamp(t_ns: int) -> Timestamp:
    return Timestamp(t_ns // 1_000_000_000, t_ns % 1_000_000_000)


def quaternion(theta_deg: float) -> Quaternion:
    half = math.radians(theta_deg) / 2.0
    return Quaternion(x=0.0, y=0.0, z=math.sin(half), w=math.cos(half))


def point(pose: LejonPose) -> Point3:
    return Point3(x=pose.x_cm / CM_PER_M, y=pose.y_cm / CM_PER_M, z=0.0)


def pose_in_frame(pose: LejonPose, stamp: Timestamp) -> PoseInFrame:
    position = Vector3(x=pose.x_cm / CM_PER_M, y=pose.y_cm / CM_PER_M, z=0.0)
    return PoseInFrame(
        timestamp=stamp, frame_id=WORLD, pose=Pose(position=position, orientation=quaternion(pose.theta_deg))
    )
