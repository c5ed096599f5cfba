"""`lejon`: one argparse tree; each command lives in the module of its name (`services/cli/NAME.py`).

Only the module of the command given is imported: `lejon send` loads the client and zenoh, not
the simulator (numpy, numba), the fit (scipy) or the plots (matplotlib), so the client commands
run on an install of the client alone. `lejon --help` (or an unknown command) imports them all.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from collections.abc import Sequence

from lejon_bus.errors import InvalidInput
from services.cli.common import ExitCode

COMMANDS: dict[str, str] = {
    "profile": "profile",
    "plan": "plan",
    "schema": "schema",
    "send": "send",
    "path": "path",
    "pause": "control",
    "resume": "control",
    "cancel": "cancel",
    "clear": "control",
    "reset-pose": "control",
    "state": "state",
    "status": "status",
    "watch": "watch",
    "lease": "lease",
    "estop": "estop",
    "run": "run",
    "demo": "demo",
    "simulate": "simulate",
    "calibrate": "calibrate",
    "eval": "eval",
    "fault": "fault",
    "web": "web",
    "bench": "bench",
    "router": "router",
    "fit": "fit",
    "umbmark": "umbmark",
    "journal": "journal",
    "hardware": "hardware",
    "fake-device": "fake_device",
    "record": "record",
    "replay": "replay",
    "foxglove": "foxglove",
}
"""Each command → its module under services.cli, which has `register(subparsers)`; a sub-parser
sets `func(args) -> exit code`. `control` serves the four requests without an argument."""


def build_parser(command: str | None = None) -> argparse.ArgumentParser:
    """Every command's parser, or (a known `command`) only that one's: its module alone is imported."""
    parser = argparse.ArgumentParser(
        prog="lejon", description="lejON on a bus: odometric navigation over zenoh"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    modules = [COMMANDS[command]] if command in COMMANDS else list(dict.fromkeys(COMMANDS.values()))
    for name in modules:
        importlib.import_module(f"services.cli.{name}").register(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser(argv[0] if argv else None).parse_args(argv)
    try:
        code: int = args.func(args)
    except InvalidInput as error:
        print(f"lejon: invalid {error.field}: {error.rule}", file=sys.stderr)
        return ExitCode.REFUSED
    except BrokenPipeError:
        _quiet_stdout()
        return ExitCode.PIPE_CLOSED
    return code


def _quiet_stdout() -> None:
    """A closed pipe ends a CLI quietly, as it ends `cat`: what is still buffered for stdout goes
    to /dev/null, so that the interpreter's flush at exit raises nothing either."""
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), sys.stdout.fileno())


if __name__ == "__main__":
    sys.exit(main())
