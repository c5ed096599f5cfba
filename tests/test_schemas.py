"""The wire contract: committed JSON Schema files match the Structs; messages round-trip."""

import msgspec
import pytest

from schemas import export
from schemas.common import Pose
from schemas.drive import Cancel, ControlRequest, SubmitPath
from schemas.figures import Curve, Rotate, Translate


def test_committed_schema_files_are_in_sync_with_the_structs() -> None:
    rendered = export.render()
    committed = {p.name: p.read_text(encoding="utf-8") for p in export.JSON_DIR.glob("*.schema.json")}
    assert sorted(committed) == sorted(rendered), "run `lejon schema export` and commit schemas/json"
    for name, text in rendered.items():
        assert committed[name] == text, f"{name} is stale: run `lejon schema export`"


def test_figures_on_the_wire_are_tagged_by_type() -> None:
    path = SubmitPath([Translate(100.0), Rotate(90.0, power=3), Curve(50.0, 90.0)], command_id="a-1")
    wire = msgspec.json.encode(path)
    assert wire == (
        b'{"figures":[{"type":"translate","distance_cm":100.0,"power":null,"correct":null},'
        b'{"type":"rotate","angle_deg":90.0,"power":3,"correct":null},'
        b'{"type":"curve","radius_cm":50.0,"angle_deg":90.0,"power":null,"correct":null}],'
        b'"command_id":"a-1","frame":"path","client":""}'
    )
    assert msgspec.json.decode(wire, type=SubmitPath) == path
    older = wire.replace(b',"client":""', b"")  # a client from before identities: anonymous
    assert msgspec.json.decode(older, type=SubmitPath) == path


def test_control_requests() -> None:
    assert msgspec.json.decode(b'{"type":"cancel","all":true}', type=ControlRequest) == Cancel(all=True)
    with pytest.raises(msgspec.ValidationError, match="command_id: give either"):
        msgspec.json.decode(b'{"type":"cancel"}', type=ControlRequest)
    with pytest.raises(msgspec.ValidationError, match="Invalid value 'jump'"):
        msgspec.json.decode(b'{"type":"jump"}', type=ControlRequest)


def test_command_ids_are_restricted() -> None:
    with pytest.raises(msgspec.ValidationError, match=r"Expected `str` matching regex .* at `\$.command_id`"):
        msgspec.json.decode(
            b'{"figures":[{"type":"rotate","angle_deg":9}],"command_id":"a b"}', type=SubmitPath
        )
    with pytest.raises(msgspec.ValidationError, match=r"length >= 1 - at `\$.figures`"):
        msgspec.json.decode(b'{"figures":[]}', type=SubmitPath)


def test_headings_stay_unwrapped_on_the_wire() -> None:
    assert msgspec.json.decode(msgspec.json.encode(Pose(1.0, 2.0, 393.0)), type=Pose).theta_deg == 393.0
