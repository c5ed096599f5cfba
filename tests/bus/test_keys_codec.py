"""The key layout and the codec: pure, no bus."""

from __future__ import annotations

import math

import msgspec
import pytest
from hypothesis import given
from hypothesis import strategies as st

from lejon_bus.codec import decode, encode
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import KEY_SPECS, Delivery, Keys, delivery_of, spec_of
from schemas import drive, rcx, steer
from schemas.common import Pose
from schemas.export import JSON_DIR
from schemas.figures import Curve, Rotate, Translate


def test_key_layout_of_one_robot() -> None:
    k = Keys("didi")
    assert k.submit == "lejon/didi/drive/submit"
    assert k.control == "lejon/didi/drive/control"
    assert k.state == "lejon/didi/drive/state"
    assert k.report == "lejon/didi/drive/report"
    assert k.event("finished") == "lejon/didi/drive/event/finished"
    assert k.events == "lejon/didi/drive/event/*"
    assert k.steer_command == "lejon/didi/steer/command"
    assert k.steer_odometry == "lejon/didi/steer/odometry"
    assert k.steer_finished == "lejon/didi/steer/finished"
    assert k.sensors == "lejon/didi/rcx/sensors"
    assert k.motors == "lejon/didi/rcx/motors"
    assert k.truth == "lejon/didi/rcx/truth"
    assert k.rcx_event == "lejon/didi/rcx/event"
    assert k.alive("steerer") == "lejon/didi/alive/steerer"
    assert k.all == "lejon/didi/**"


@pytest.mark.parametrize("robot", ["", "a/b", "*", "di di", "x" * 65, "$x", "a?"])
def test_robot_id_must_be_one_key_chunk(robot: str) -> None:
    with pytest.raises(InvalidInput) as info:
        Keys(robot)
    assert info.value.field == "robot"


def test_every_key_has_its_message_type_and_policy() -> None:
    k = Keys("r1")
    assert spec_of(k.submit).message is drive.SubmitPath  # type: ignore[union-attr]
    assert spec_of(k.event("cancelled")).message is drive.MotionEvent  # type: ignore[union-attr]
    assert spec_of(k.motors).message is rcx.MotorCommand  # type: ignore[union-attr]
    assert spec_of(k.steer_command).message == steer.SteerCommand  # type: ignore[union-attr]
    assert spec_of(k.alive("rcx-sim")).role == "liveliness"  # type: ignore[union-attr]
    assert spec_of("lejon/r1/drive/event/a/b") is None
    assert spec_of("lejon/r1/drive/event/") is None
    assert spec_of("other/r1/drive/submit") is None
    assert delivery_of(k.report) is Delivery.LATEST
    assert delivery_of(k.steer_odometry) is Delivery.LATEST
    assert delivery_of(k.truth) is Delivery.LATEST
    for key in (k.steer_command, k.steer_finished, k.sensors, k.motors):
        assert delivery_of(key) is Delivery.RELIABLE
    for key in (k.event("failed"), k.rcx_event):  # to clients: never held up by a slow one
        assert delivery_of(key) is Delivery.FANOUT


def test_every_schema_named_by_a_key_is_exported() -> None:
    for spec in KEY_SPECS:
        for stem in (spec.schema, spec.reply_schema):
            if stem:
                assert (JSON_DIR / f"{stem}.schema.json").is_file(), stem


def test_codec_is_compact_json_and_round_trips_unions() -> None:
    path = drive.SubmitPath([Translate(100.0), Rotate(-90.0, power=3), Curve(20.0, 45.0)], command_id="c-1")
    data = encode(path)
    assert data.startswith(b'{"figures":[{"type":"translate","distance_cm":100.0')
    assert decode(data, drive.SubmitPath) == path
    reply = decode(b'{"type":"rejected","field":"figures[0]","rule":"x"}', drive.SubmitReply)
    assert reply == drive.Rejected("figures[0]", "x")


@pytest.mark.parametrize(
    ("data", "field", "rule_part"),
    [
        (b"{not json", "message", "not valid JSON"),
        (b'{"figures":[{"type":"translate","distance_cm":NaN}]}', "message", "not valid JSON"),
        (b'{"figures":[{"type":"translate","distance_cm":1e999}]}', "figures[0].distance_cm", "out of range"),
        (b'{"figures":[{"type":"translate","distance_cm":0}]}', "figures[0].distance_cm", "must not be zero"),
        (b'{"figures":[{"type":"jump","distance_cm":1}]}', "figures[0].type", "Invalid value 'jump'"),
        (b'{"figures":[{"type":"curve","radius_cm":-1,"angle_deg":9}]}', "figures[0].radius_cm", "greater"),
        (b'{"figures":[{"type":"rotate","angle_deg":9,"power":-1}]}', "figures[0].power", ">= 0"),
        (b'{"figures":[]}', "figures", "length >= 1"),
        (b'{"figures":[{"type":"rotate","angle_deg":9}],"command_id":"a b"}', "command_id", "regex"),
        (b'{"figures":[{"type":"rotate","angle_deg":9}],"extra":1}', "extra", "unknown field"),
    ],
)
def test_decode_errors_name_the_field_and_the_rule(data: bytes, field: str, rule_part: str) -> None:
    with pytest.raises(InvalidInput) as info:
        decode(data, drive.SubmitPath)
    assert info.value.field == field
    assert rule_part.lower() in info.value.rule.lower()


def test_decode_root_prefixes_the_field() -> None:
    with pytest.raises(InvalidInput) as info:
        decode(b'{"type":"accepted"}', drive.SubmitReply, "reply")
    assert info.value.field.startswith("reply")


finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@given(finite, finite, finite)
def test_pose_round_trips_bit_for_bit(x: float, y: float, theta: float) -> None:
    pose = Pose(x, y, theta)
    back = decode(encode(pose), Pose)
    assert (back.x_cm, back.y_cm, back.theta_deg) == (x, y, theta)
    assert all(
        math.copysign(1, a) == math.copysign(1, b)
        for a, b in zip((x, y, theta), msgspec.structs.astuple(back), strict=True)
    )
