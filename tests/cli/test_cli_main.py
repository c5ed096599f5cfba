"""`lejon`'s command table: every command in the module of its name, loaded alone; the exit codes."""

from __future__ import annotations

import argparse

import pytest

from services.cli.common import ExitCode
from services.cli.main import COMMANDS, build_parser, main


def commands_of(parser: argparse.ArgumentParser) -> set[str]:
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return set(sub.choices)


def test_the_whole_parser_has_exactly_the_commands_of_the_table() -> None:
    assert commands_of(build_parser()) == set(COMMANDS)


@pytest.mark.parametrize("command", sorted(COMMANDS))
def test_a_command_s_parser_holds_it_and_only_its_module_s_commands(command: str) -> None:
    alone = commands_of(build_parser(command))
    assert command in alone
    assert alone == {name for name, module in COMMANDS.items() if module == COMMANDS[command]}


def test_an_unknown_command_is_refused_with_the_list_of_commands(capsys: pytest.CaptureFixture[str]) -> None:
    with pytest.raises(SystemExit) as done:
        main(["fly"])
    assert done.value.code == 2
    err = capsys.readouterr().err
    assert "invalid choice: 'fly'" in err and "umbmark" in err and "send" in err


def test_the_exit_codes_are_the_documented_contract() -> None:
    assert [(c.name, int(c)) for c in ExitCode][:5] == [
        ("DONE", 0),
        ("FAILED", 1),
        ("REFUSED", 2),
        ("NO_DAEMON", 3),
        ("LOGIN_REFUSED", 4),
    ]


def test_refused_input_exits_2_naming_the_field(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["plan", "curve", "30"]) == ExitCode.REFUSED
    assert "lejon: invalid curve: takes 2 value(s): radius_cm angle_deg" in capsys.readouterr().err
