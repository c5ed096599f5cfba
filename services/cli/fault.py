"""`lejon fault`: inject faults into the simulated RCX (simulator only), to rehearse failures.

Each command sets the whole fault state (`schemas.rcx.RcxFault`) on `rcx/fault`; `lejon fault`
alone clears every fault. With the secure router only the `robot` identity may inject. The
command says "fault set" only once the RCX's `rcx/event` `fault` acknowledges it, and exits 1
saying it could not be confirmed otherwise (a denied put vanishes without an error).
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
from schemas.rcx import RcxEvent, RcxFault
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
        confirmed = asyncio.run(_send(Keys(args.robot), fault, bus_options(args, "client")))
    except zenoh.ZError as error:
        print(f"lejon: cannot join the bus ({str(error).split(' at /')[0].strip()})", file=sys.stderr)
        return ExitCode.NO_DAEMON
    wanted = msgspec.json.encode(fault).decode()
    if not confirmed:
        print(
            f"lejon: the fault on {args.robot} could not be confirmed: the RCX did not acknowledge "
            f"{wanted} within {CONFIRM_S:g} s (no simulator runs for {args.robot}, or the access control "
            f"denies {Keys(args.robot).fault} to this user; only the robot identity may inject)",
            file=sys.stderr,
        )
        return ExitCode.FAILED
    print(f"fault set on {args.robot}: {wanted} (the RCX acknowledged it)")
    return ExitCode.DONE


CONFIRM_S = 2.0
"""How long `lejon fault` waits for the RCX's `fault` event before it says it is not confirmed."""


async def _send(keys: Keys, fault: RcxFault, options: BusOptions) -> bool:
    """Publish the fault; True once the RCX's `fault` event says this fault is in force (a put the
    access control denies vanishes without an error: only the acknowledgement tells)."""
    async with Bus(options) as bus:
        events = bus.subscribe(keys.rcx_event, RcxEvent)
        with contextlib.suppress(BusError):  # a round trip: the subscription is declared at the router
            await bus.query_raw(keys.state, None, timeout=1.0)
        bus.publish(keys.fault, fault)
        try:
            async with asyncio.timeout(CONFIRM_S):
                while True:
                    event = await events.get(CONFIRM_S)
                    if event.kind == "fault" and event.reason == msgspec.json.encode(fault).decode():
                        return True
        except TimeoutError:
            return False
