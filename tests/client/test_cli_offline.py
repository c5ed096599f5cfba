"""The client CLI without a daemon: exit 3 within the timeout, bad input refused (exit 2) first."""

import json
import time
from pathlib import Path

import pytest
import zenoh

from lejon_bus.errors import InvalidInput
from lejon_bus.session import BusOptions, make_config
from schemas.common import Pose
from schemas.drive import CurrentFigure, DriveState, MotionEvent, MotionReport, QueuedPath
from schemas.figures import Curve, Rotate, Translate
from services.cli.formatting import event_line, heading_text, state_text
from services.cli.main import main
from services.cli.path import load_path


def test_nothing_listening_exits_3_with_a_clear_message(
    endpoint: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["send", "translate", "100", "--connect", endpoint]) == 3
    err = capsys.readouterr().err
    assert f"cannot reach a lejon daemon at {endpoint}" in err
    assert "lejon run" in err


def test_a_bus_without_drive_model_exits_3_within_the_timeout(
    endpoint: str, capsys: pytest.CaptureFixture[str]
) -> None:
    with zenoh.open(make_config(BusOptions.for_daemon(listen=(endpoint,)))):
        start = time.monotonic()
        assert main(["state", "--connect", endpoint, "--timeout", "0.5"]) == 3
        elapsed = time.monotonic() - start
    assert "no lejon daemon for robot 'didi' answered within 0.5 s" in capsys.readouterr().err
    assert elapsed < 5.0  # bounded by the timeout (plus a session open), never a hang


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["send", "curve", "10"], "lejon: invalid curve: takes 2 value(s): radius_cm angle_deg"),
        (["send", "translate", "0"], "lejon: invalid distance_cm: must not be zero"),
        (["send", "rotate", "nan"], "lejon: invalid angle_deg: must be a finite number"),
        (["send", "translate", "10", "--robot", "a/b"], "lejon: invalid robot: must be 1-64 characters"),
    ],
)
def test_bad_input_exits_2_before_connecting(
    argv: list[str], message: str, endpoint: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main([*argv, "--connect", endpoint]) == 2
    assert capsys.readouterr().err.startswith(message)


def test_path_files_in_json_and_toml(tmp_path: Path) -> None:
    json_file = tmp_path / "p.json"
    json_file.write_text('[{"type": "translate", "distance_cm": 50}, {"type": "curve", "radius_cm": 30, '
                         '"angle_deg": -90, "power": 5}]')  # fmt: skip
    assert load_path(json_file) == [Translate(50.0), Curve(30.0, -90.0, power=5)]
    toml_file = tmp_path / "p.toml"
    toml_file.write_text('[[figures]]\ntype = "rotate"\nangle_deg = 90\n\n[[figures]]\ntype = "translate"\n'
                         "distance_cm = -20.5\n")  # fmt: skip
    assert load_path(toml_file) == [Rotate(90.0), Translate(-20.5)]


@pytest.mark.parametrize(
    ("name", "text", "field", "rule"),
    [
        ("p.json", '[{"type": "rotate", "angle_deg": 5}, {"type": "curve", "radius_cm": 0, "angle_deg": 9}]',
         "figures[1].radius_cm", "must be greater than zero"),
        ("p.json", '[{"type": "spin", "angle_deg": 9}]', "figures[0].type", "Invalid value 'spin'"),
        ("p.json", "[]", "figures", "Expected `array` of length >= 1"),
        ("p.json", '[{"type": "rotate", "angle_deg": NaN}]', "file", "is not valid JSON"),
        ("p.toml", 'figure = 1', "figures", "missing: a TOML path file is a [[figures]] array of tables"),
        ("p.toml", "[[figures]\n", "file", "is not valid TOML"),
    ],
)  # fmt: skip
def test_bad_path_files_name_the_field(tmp_path: Path, name: str, text: str, field: str, rule: str) -> None:
    file = tmp_path / name
    file.write_text(text)
    with pytest.raises(InvalidInput) as error:
        load_path(file)
    assert error.value.field == field
    assert error.value.rule.startswith(rule)


def test_a_missing_path_file_exits_2(
    tmp_path: Path, endpoint: str, capsys: pytest.CaptureFixture[str]
) -> None:
    assert main(["path", str(tmp_path / "none.json"), "--connect", endpoint]) == 2
    assert "lejon: invalid file: cannot be read (No such file or directory" in capsys.readouterr().err


def test_state_and_event_lines() -> None:
    state = DriveState(
        state="PAUSED",
        current=CurrentFigure("a", 1, Curve(30.0, -90.0, power=6)),
        queue=[QueuedPath("b", [Translate(50.0), Rotate(45.5)])],
        pose=Pose(120.5, -3.25, 92.0),
        local_pose=Pose(10.0, 0.0, 2.0),
        steerer_alive=True,
        rcx_alive=False,
    )
    assert state_text(state).splitlines() == [
        "state    PAUSED  (steerer alive, rcx absent)",
        "current  a #1 curve(radius_cm=30, angle_deg=-90, power=6)",
        "queued   b: translate(distance_cm=50), rotate(angle_deg=45.5)",
        "pose     x   120.50 cm  y    -3.25 cm  θ    92.00°  "
        "(local x    10.00 cm  y     0.00 cm  θ     2.00°)",
    ]
    report = MotionReport("a", 1, 7, "MOVING", Pose(1.0), Pose(2.0), 0.25, -1.5)
    assert json.loads(event_line(report, as_json=True)) == {
        "kind": "report", "command_id": "a", "figure_index": 1, "time_base": 7, "state": "MOVING",
        "pose": {"x_cm": 1.0, "y_cm": 0.0, "theta_deg": 0.0},
        "global_pose": {"x_cm": 2.0, "y_cm": 0.0, "theta_deg": 0.0},
        "lateral_error_cm": 0.25, "directional_error_deg": -1.5,
    }  # fmt: skip
    event = MotionEvent("failed", "a", 1, Pose(1.0), Pose(2.0), "steerer not alive")
    assert event_line(event, as_json=False).endswith("(steerer not alive)")
    assert event_line(event, as_json=False).startswith("failed    a #1  local x     1.00 cm")


def test_headings_print_wrapped_and_the_turns_beside() -> None:
    assert heading_text(92.0) == "θ    92.00°"
    assert heading_text(1296.0) == "θ  -144.00° (+3 turns)"
    assert heading_text(-450.0) == "θ   -90.00° (-1 turn)"
    assert heading_text(-180.0) == "θ   180.00°"
