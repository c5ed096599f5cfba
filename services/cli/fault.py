"""`lejon fault`: inject faults into the simulated RCX (simulator only), to rehearse failures.

Each command sets the whole fault state (`schemas.rcx.RcxFault`) on `rcx/fault`; `lejon fault`
alone clears every fault. With the secure router only the `robot` identity may inject.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import sys

import msgspec
import zenoh

from lejon_bus.bridge import Bus, BusError
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.rcx import RcxFault
from services.cli.common import ExitCode, Subparsers, add_bus_arguments, bus_options


def register(sub: Subparsers) -> None:
    p = sub.add_parser("fault", help="inject faults into the simulated RCX (none given: clear them)")
    p.add_argument("--robot", default="didi", metavar="ID")
    p.add_argument("--block", action="store_true", help="hold the robot: its wheels do not turn")
    p.add_argument(
        "--stall", choices=["left", "right"], default=None, help="jam one motor: its wheel stands still"
    )
    p.add_argument(
        "--battery", type=float, default=1.0, metavar="F", help="sag the battery to F of its torque"
    )
    p.add_argument("--delay-ms", type=float, default=0.0, metavar="MS", help="publish each sample late")
    p.add_argument("--drop", type=float, default=0.0, metavar="P", help="drop each sample with probability P")
    add_bus_arguments(p, "client")
    p.set_defaults(func=_fault)


def _fault(args: argparse.Namespace) -> int:
    try:
        fault = msgspec.convert(
            {
                "blocked": args.block,
                "stalled": args.stall,
                "battery": args.battery,
                "delay_ms": args.delay_ms,
                "drop": args.drop,
            },
            RcxFault,
        )
    except msgspec.ValidationError as error:
        raise InvalidInput.from_msgspec(error) from error
    try:
        asyncio.run(_send(Keys(args.robot), fault, bus_options(args, "client")))
    except zenoh.ZError as error:
        print(f"lejon: cannot join the bus ({str(error).split(' at /')[0].strip()})", file=sys.stderr)
        return ExitCode.NO_DAEMON
    print(f"fault set on {args.robot}: {msgspec.json.encode(fault).decode()}")
    return ExitCode.DONE


async def _send(keys: Keys, fault: RcxFault, options: BusOptions) -> None:
    async with Bus(options) as bus:
        bus.publish(keys.fault, fault)
        with contextlib.suppress(BusError):  # a round trip, so that the put has left before we close
            await bus.query_raw(keys.state, None, timeout=1.0)
