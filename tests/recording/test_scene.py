"""What Foxglove is shown: the poses (odometric, true, target), frames and tracks derived from the
bus messages, as the foxglove-sdk's protobuf messages; decoded here by a small wire reader."""

from __future__ import annotations

import json
import math
import struct
from pathlib import Path

import pytest
from mcap.reader import make_reader
from recorded import Run, caught_up, daemon, drive, held_past_setups, recording

from lejon_bus.codec import decode, encode
from schemas.common import Pose
from schemas.figures import Translate
from schemas.rcx import TruthPose
from services.recording.read import Recorded, read_recording
from services.recording.scene import SCHEMAS, Scene

Fields = dict[int, list[object]]


def wire(data: bytes) -> Fields:
    """A protobuf message's fields: number → values (varint int, fixed64 double, bytes)."""
    out: Fields = {}
    i = 0

    def varint() -> int:
        nonlocal i
        shift = value = 0
        while True:
            byte = data[i]
            i += 1
            value |= (byte & 0x7F) << shift
            shift += 7
            if byte < 0x80:
                return value

    while i < len(data):
        tag = varint()
        number, kind = tag >> 3, tag & 7
        value: object
        if kind == 0:
            value = varint()
        elif kind == 1:
            value = struct.unpack_from("<d", data, i)[0]
            i += 8
        elif kind == 2:
            size = varint()
            value = data[i : i + size]
            i += size
        elif kind == 5:
            value = struct.unpack_from("<f", data, i)[0]
            i += 4
        else:
            raise ValueError(f"wire type {kind}")
        out.setdefault(number, []).append(value)
    return out


def double(fields: Fields, number: int) -> float:
    value = fields.get(number, [0.0])[0]  # proto3 leaves a zero out
    assert isinstance(value, float)
    return value


def sub(fields: Fields, number: int) -> Fields:
    value = fields.get(number, [b""])[0]
    assert isinstance(value, bytes)
    return wire(value)


def numbers(message: str) -> dict[str, int]:
    """The field numbers of a foxglove message, read from the FileDescriptorSets the sdk ships
    (FileDescriptorSet.file = 1; FileDescriptorProto.message_type = 4; DescriptorProto.name = 1,
    .field = 2; FieldDescriptorProto.name = 1, .number = 3)."""
    for schema in SCHEMAS.values():
        for file in wire(bytes(schema.data))[1]:
            assert isinstance(file, bytes)
            for kind in wire(file).get(4, []):
                assert isinstance(kind, bytes)
                proto = wire(kind)
                if proto[1] == [message.encode()]:
                    out = {}
                    for one in proto[2]:
                        assert isinstance(one, bytes)
                        f = wire(one)
                        name, number = f[1][0], f[3][0]
                        assert isinstance(name, bytes) and isinstance(number, int)
                        out[name.decode()] = number
                    return out
    raise KeyError(message)


def pose_of(pose_in_frame: bytes) -> tuple[float, float, float, str]:
    """PoseInFrame → (x m, y m, θ deg, frame id)."""
    n, p, q = numbers("PoseInFrame"), numbers("Pose"), numbers("Quaternion")
    f = wire(pose_in_frame)
    pose = sub(f, n["pose"])
    position, orientation = sub(pose, p["position"]), sub(pose, p["orientation"])
    theta = math.degrees(2.0 * math.atan2(double(orientation, q["z"]), double(orientation, q["w"])))
    frame = f[n["frame_id"]][0]
    assert isinstance(frame, bytes)
    return double(position, 1), double(position, 2), theta, frame.decode()


def test_that_a_true_pose_becomes_a_pose_in_frame_a_transform_and_a_segment() -> None:
    scene = Scene()
    first = scene.feed("lejon/didi/rcx/truth", encode(TruthPose(1, 100.0, Pose(10.0, 0.0, 0.0))), 10**9)
    assert [d.topic for d in first] == ["/didi/pose/true", "/tf"]
    second = scene.feed("lejon/didi/rcx/truth", encode(TruthPose(2, 200.0, Pose(20.0, 5.0, 30.0))), 2 * 10**9)
    assert [(d.topic, d.schema) for d in second] == [
        ("/didi/pose/true", "foxglove.PoseInFrame"),
        ("/tf", "foxglove.FrameTransform"),
        ("/didi/tracks", "foxglove.SceneUpdate"),
    ]
    x, y, theta, frame = pose_of(second[0].data)
    assert (x, y, theta, frame) == (pytest.approx(0.20), pytest.approx(0.05), pytest.approx(30.0), "world")
    stamp = sub(wire(second[0].data), numbers("PoseInFrame")["timestamp"])
    assert stamp.get(1) == [2]  # seconds of the bus time
    tf, t = wire(second[1].data), numbers("FrameTransform")
    assert (tf[t["parent_frame_id"]], tf[t["child_frame_id"]]) == ([b"world"], [b"didi/true"])
    entity = sub(wire(second[2].data), numbers("SceneUpdate")["entities"])
    assert entity[numbers("SceneEntity")["frame_id"]] == [b"world"]
    line = sub(entity, numbers("SceneEntity")["lines"])
    points = [wire(p) for p in line[numbers("LinePrimitive")["points"]] if isinstance(p, bytes)]
    assert [(double(p, 1), double(p, 2)) for p in points] == [(0.10, 0.0), (0.20, 0.05)]
    assert scene.feed("lejon/didi/rcx/sensors", b"{}", 0) == []
    assert scene.feed("lejon/didi/rcx/truth", b"not json", 0) == []


@pytest.mark.asyncio
async def test_that_a_recorded_run_shows_its_poses_and_targets_in_foxglove_schemas(tmp_path: Path) -> None:
    out = tmp_path / "run.mcap"
    run = Run()
    async with daemon(["didi"]) as endpoint, recording(endpoint, ["didi"], out) as recorder:
        await drive(endpoint, ["didi"], [Translate(40.0), Translate(-20.0)], run)
        await recorder.until(caught_up(run.seen), timeout=10.0)
    got = read_recording(out)
    by_topic: dict[str, list[bytes]] = {}
    for m in got.messages:
        by_topic.setdefault(m.key, []).append(m.payload)
    assert {"/didi/pose/odometry", "/didi/pose/true", "/didi/pose/target", "/tf", "/didi/tracks"} <= set(
        by_topic
    )
    with out.open("rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None
    fox = {s.name: s for s in summary.schemas.values() if s.encoding == "protobuf"}
    assert set(fox) == set(SCHEMAS) and all(fox[n].data == SCHEMAS[n].data for n in fox)
    assert {c.message_encoding for c in summary.channels.values() if c.topic.startswith("/")} == {"protobuf"}
    end = run.ends["didi"][-1].global_pose
    x, y, theta, _ = pose_of(by_topic["/didi/pose/odometry"][-1])
    assert (x, y, theta) == (
        pytest.approx(end.x_cm / 100),
        pytest.approx(end.y_cm / 100),
        pytest.approx(end.theta_deg),
    )
    targets = [pose_of(p) for p in by_topic["/didi/pose/target"]]
    assert targets[0][:3] == (pytest.approx(0.40), pytest.approx(0.0), pytest.approx(0.0))
    assert targets[-1][0] == pytest.approx(0.20, abs=0.03)  # back 20 cm from where the first ended
    truth = [decode(m.payload, TruthPose).pose for m in got.bus() if m.key.endswith("rcx/truth")]
    assert [pose_of(p)[0] for p in by_topic["/didi/pose/true"]] == pytest.approx(
        [t.x_cm / 100 for t in truth]
    )


@pytest.mark.asyncio
async def test_that_a_figures_first_target_does_not_depend_on_when_the_events_came(tmp_path: Path) -> None:
    """A recorder may take the drive-model's reports and events (the events' thread) long after
    the steering commands (the loop's), seen under load: a lockstep figure lasts a tenth of a
    second. Each figure's first target is shown from the pose its `started` event gives,
    whichever came first, not from the pose last seen at its set-up."""
    out = tmp_path / "run.mcap"
    run = Run()
    async with daemon(["didi"]) as endpoint, recording(endpoint, ["didi"], out) as recorder:
        await drive(endpoint, ["didi"], [Translate(40.0), Translate(-20.0)], run)
        await recorder.until(caught_up(run.seen), timeout=10.0)
    bus = read_recording(out).bus()

    def first_targets(messages: list[Recorded]) -> dict[int, tuple[float, float, float, str]]:
        """Each figure's first target, by the figure whose set-up or `started` came last."""
        scene, current, first = Scene(), -1, {}
        for m in messages:
            if m.key.endswith("drive/event/started") or b'"type":"setup"' in m.payload:
                current = json.loads(m.payload)["figure_index"]
            for d in scene.feed(m.key, m.payload, m.log_time_ns):
                if d.topic == "/didi/pose/target":
                    first.setdefault(current, pose_of(d.data))
        kept = scene.robots["didi"]
        assert not (kept.starts or kept.pending or kept.begun)  # nothing kept of the ended figures
        return first

    in_order = first_targets(bus)
    assert first_targets(held_past_setups(bus, ("drive/event/finished", "drive/report"))) == in_order
    assert in_order[0][:3] == (pytest.approx(0.40), pytest.approx(0.0), pytest.approx(0.0))
    assert in_order[1][0] == pytest.approx(0.20, abs=0.03)  # back 20 cm from where the first ended
