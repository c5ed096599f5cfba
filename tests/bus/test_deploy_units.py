"""The shipped systemd units start commands that `lejon` accepts (the fleet's too)."""

from __future__ import annotations

import shlex
from pathlib import Path

import pytest

from services.cli.main import build_parser

UNITS = sorted((Path(__file__).resolve().parents[2] / "deploy" / "systemd").glob("*.service"))
ENVIRONMENT = {"${LEJON_ROBOTS}": "didi-1,didi-2", "$LEJON_ARGS": "--seed 3", "%i": "didi"}


@pytest.mark.parametrize("unit", UNITS, ids=[u.name for u in UNITS])
def test_that_the_unit_runs_a_lejon_command_that_parses(unit: Path) -> None:
    lines = [line for line in unit.read_text().splitlines() if line.startswith("ExecStart=")]
    assert len(lines) == 1
    command = lines[0].removeprefix("ExecStart=")
    for name, value in ENVIRONMENT.items():
        command = command.replace(name, value)
    binary, *args = shlex.split(command)
    assert binary.endswith("/lejon")
    parsed = build_parser().parse_args(args)
    assert parsed.command in ("run", "router")


def test_that_the_fleet_and_the_router_units_are_shipped() -> None:
    assert {"lejon-fleet@.service", "lejon-router.service"} <= {u.name for u in UNITS}
