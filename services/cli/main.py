"""`lejon`: one argparse tree; each concern's commands live in their own module."""

from __future__ import annotations

import argparse
import os
import sys
from collections.abc import Sequence

from lejon_bus.errors import InvalidInput
from services.cli import (
    bench,
    client,
    daemon,
    demo,
    evaluate,
    fault,
    fit,
    inspect,
    journal,
    router,
    simulate,
    umbmark,
    web,
)

COMMAND_MODULES = (
    inspect,
    client,
    daemon,
    demo,
    simulate,
    evaluate,
    fault,
    web,
    bench,
    router,
    fit,
    umbmark,
    journal,
)
"""Each module has `register(subparsers)`; a sub-parser sets `func(args) -> exit code`."""


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="lejon", description="lejON on a bus: odometric navigation over zenoh"
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for module in COMMAND_MODULES:
        module.register(sub)
    return parser


EXIT_PIPE_CLOSED = 141
"""The reader of stdout went away (`lejon send ... --json | head -1`): 128 + SIGPIPE, as a shell
reports a tool that the signal ended."""


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except InvalidInput as error:
        print(f"lejon: invalid {error.field}: {error.rule}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        _quiet_stdout()
        return EXIT_PIPE_CLOSED
    return code


def _quiet_stdout() -> None:
    """A closed pipe ends a CLI quietly, as it ends `cat`: what is still buffered for stdout goes
    to /dev/null, so that the interpreter's flush at exit raises nothing either."""
    with open(os.devnull, "w") as devnull:
        os.dup2(devnull.fileno(), sys.stdout.fileno())


if __name__ == "__main__":
    sys.exit(main())
