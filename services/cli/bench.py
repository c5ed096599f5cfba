"""`lejon bench [loop|submit|lockstep|batch|fleet] [--json] [sizes...]`: measure this machine.

Without a name it runs every benchmark at its default sizes (under 10 minutes); `--json` prints
one JSON object (the figures and `machine`) on stdout, progress on stderr. Exit 1 when a
benchmark failed (its key is null).
"""

from __future__ import annotations

import argparse
import asyncio
import sys
from typing import Any

import msgspec

from lejon_bus.errors import InvalidInput
from services.bench import suite
from services.cli.common import ExitCode, Subparsers


def register(sub: Subparsers) -> None:
    sizes = "; ".join(f"{name}: {b.sizes}" for name, b in suite.BENCHMARKS.items())
    p = sub.add_parser("bench", help="measure latency, throughput and scale on this machine")
    p.add_argument("name", nargs="?", choices=list(suite.BENCHMARKS), help="one benchmark (default: all)")
    p.add_argument("sizes", nargs="*", type=int, help=f"instead of the default sizes ({sizes})")
    p.add_argument(  # takes the sizes after it too, so that `bench batch --json 1 100` parses
        "--json", nargs="*", type=int, default=None, metavar="SIZE", help="one JSON object on stdout"
    )
    p.set_defaults(func=_bench)


def _bench(args: argparse.Namespace) -> int:
    as_json = args.json is not None
    args.sizes = [*args.sizes, *(args.json or ())]
    if args.sizes and args.name is None:
        raise InvalidInput("sizes", "are given per benchmark: name one (e.g. `lejon bench batch 1 100`)")
    if any(n < 1 for n in args.sizes):
        raise InvalidInput("sizes", "must be positive integers")
    names = [args.name] if args.name else list(suite.BENCHMARKS)
    report = _silent if as_json else _print
    result = asyncio.run(suite.run(names, args.sizes, report))
    if as_json:
        sys.stdout.buffer.write(suite.to_json(result) + b"\n")
    else:
        m = result["machine"]
        print(f"machine: {m.cores} cores, {m.cpu}")
    return ExitCode.FAILED if any(result[name] is None for name in names) else ExitCode.DONE


def _silent(name: str, figures: Any) -> None:
    pass


def _print(name: str, figures: Any) -> None:
    rows = figures if isinstance(figures, list) else [figures]
    print(f"## {name}")
    for row in rows:
        fields = msgspec.structs.asdict(row)
        print("  " + "  ".join(f"{k} {_fmt(v)}" for k, v in fields.items()))
    sys.stdout.flush()


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:,.0f}" if abs(value) >= 100 else f"{value:.3g}"
    return str(value)
