"""`lejon`: one argparse tree; each concern's commands live in their own module."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from lejon_bus.errors import InvalidInput
from services.cli import (
    bench,
    client,
    daemon,
    demo,
    estop,
    evaluate,
    fault,
    fit,
    inspect,
    lease,
    router,
    simulate,
    umbmark,
    web,
)

COMMAND_MODULES = (
    inspect,
    client,
    lease,
    estop,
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


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        code: int = args.func(args)
    except InvalidInput as error:
        print(f"lejon: invalid {error.field}: {error.rule}", file=sys.stderr)
        return 2
    return code


if __name__ == "__main__":
    sys.exit(main())
