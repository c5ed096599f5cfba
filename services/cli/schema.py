"""`lejon schema export`: the JSON Schema of the wire messages, into schemas/json/ (or --dir)."""

from __future__ import annotations

import argparse
from pathlib import Path

from schemas import export
from services.cli.common import ExitCode, Subparsers


def register(sub: Subparsers) -> None:
    p = sub.add_parser("schema", help="JSON Schema of the wire messages")
    p.add_argument("action", choices=["export"])
    p.add_argument("--dir", type=Path, default=export.JSON_DIR)
    p.set_defaults(func=_schema)


def _schema(args: argparse.Namespace) -> int:
    for path in export.export(args.dir):
        print(path)
    return ExitCode.DONE
