"""`lejon run`: the daemon. All three services in one process by default, or any subset of them;
`--robots didi-1,didi-2,...` runs a fleet on one session, each robot with its own keys and seed.

SIGINT/SIGTERM end the running figure with `cancelled`, stop the motors, close the session and
exit 0 within 2 s. Exit 1 when a service dies by itself (e.g. a lockstep timeout), 3 when the bus
cannot be joined (an endpoint in use or unreachable), 5 when the drive-model's journal cannot be
used (`lejon journal check|repair`; before any service starts). Logs go to stderr.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import signal
import sys
from pathlib import Path
from typing import get_args

import zenoh

from lejon_bus.errors import InvalidInput
from lejon_bus.keys import SERVICES, check_client
from schemas.clients import Role
from schemas.profile import ControllerName
from services.cli.common import ExitCode, Subparsers, add_bus_arguments, bus_options
from services.cli.hardware import add_run_arguments, device_factory, robot_profile
from services.daemon import STOP_REASON, RobotOptions, parse_robots, parse_services, running_fleet
from services.drive_model.core import QUEUE_LIMIT
from services.drive_model.journal import JournalError, default_state_dir
from services.rcx_sim.service import LOCKSTEP_TIMEOUT_S

log = logging.getLogger("lejon.daemon")

STOP_BUDGET_S = 1.8
"""Stopping takes well under this; past it the process exits hard rather than hang."""


def register(sub: Subparsers) -> None:
    p = sub.add_parser("run", help="run the services of a robot (the daemon)")
    p.add_argument("--robot", default="didi", metavar="ID")
    p.add_argument(
        "--robots",
        default=None,
        metavar="ID,ID,...",
        help="a fleet on one session instead of --robot: each robot its own keys and services, "
        "robot i with seed S + i",
    )
    p.add_argument("--profile", default=None, metavar="NAME|PATH", help="default didi (--hardware nxt: nxt)")
    p.add_argument(
        "--services", default=",".join(SERVICES), help=f"comma-separated subset of {','.join(SERVICES)}"
    )
    p.add_argument("--mode", choices=["realtime", "lockstep"], default="realtime")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.add_argument("--no-noise", action="store_true", help="an ideal simulated robot")
    p.add_argument(
        "--noise-stream",
        type=int,
        default=0,
        metavar="K",
        help="the same simulated robot (its seed) on other slip noise, K > 0: new runs, e.g. to check a "
        "calibration (default 0: the seed's own)",
    )
    p.add_argument(
        "--controller", choices=get_args(ControllerName), default=None, help="default: the profile's"
    )
    p.add_argument("--lockstep-timeout", type=float, default=LOCKSTEP_TIMEOUT_S, metavar="S")
    p.add_argument(
        "--state-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"the drive-model's journal (ids, paths, outcomes, pose) lives here "
        f"(default {default_state_dir()}, or $LEJON_STATE_DIR)",
    )
    p.add_argument(
        "--queue-limit",
        type=int,
        default=QUEUE_LIMIT,
        metavar="N",
        help=f"figures that may wait before a submit is refused (default {QUEUE_LIMIT})",
    )
    p.add_argument(
        "--role",
        action="append",
        default=[],
        metavar="CLIENT=ROLE",
        help="a client's role: observer, operator or supervisor (repeatable; others are operators); "
        "behind the secure router give the roles of its ACL",
    )
    p.add_argument("--log-level", default="INFO", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    add_run_arguments(p)
    add_bus_arguments(p, "daemon")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(
        level=args.log_level, stream=sys.stderr, format="%(asctime)s %(name)s %(levelname)s %(message)s"
    )
    parse_services(args.services)  # refuse a bad list before joining the bus
    if args.queue_limit < 1:
        raise InvalidInput("queue-limit", f"must be at least 1, got {args.queue_limit}")
    if args.noise_stream < 0:
        raise InvalidInput("noise-stream", f"must be 0 or more, got {args.noise_stream}")
    args.robots = parse_robots(args.robots) if args.robots is not None else (args.robot,)
    args.device = None
    if args.hardware is not None:  # a real robot: a bridge in the RCX's place
        if args.mode != "realtime" or len(args.robots) != 1:
            raise InvalidInput("hardware", "runs one robot in realtime (a brick keeps its own time)")
        args.device, _ = device_factory(args)
        args.profile = robot_profile(args, args.profile)
    elif args.profile is None:
        args.profile = "didi"
    args.roles = parse_roles(args.role)
    return asyncio.run(_serve(args))


def parse_roles(entries: list[str]) -> dict[str, Role]:
    """`alice=supervisor` → {"alice": "supervisor"}; a bad name or role is refused by name."""
    roles: dict[str, Role] = {}
    for entry in entries:
        client, _, role = entry.partition("=")
        check_client(client)
        if role not in get_args(Role):
            raise InvalidInput("role", f"{entry!r}: the role must be one of {', '.join(get_args(Role))}")
        roles[client] = role  # type: ignore[assignment]
    return roles


async def _serve(args: argparse.Namespace) -> int:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    stack = contextlib.AsyncExitStack()
    try:
        options = RobotOptions(
            args.profile,
            args.services,
            args.mode,
            noise=not args.no_noise,
            controller=args.controller,
            lockstep_timeout_s=args.lockstep_timeout,
            queue_limit=args.queue_limit,
            state_dir=args.state_dir or default_state_dir(),
            noise_stream=args.noise_stream,
            device=args.device,
            roles=args.roles,
        )
        context = running_fleet(args.robots, options, args.seed, bus_options(args, "daemon"))
        fleet = await stack.enter_async_context(context)
    except zenoh.ZError as error:
        detail = str(error).split(" at /")[0].strip()  # zenoh appends its source location
        print(f"lejon: cannot join the bus: {detail}", file=sys.stderr)
        return ExitCode.NO_DAEMON
    except JournalError as error:  # before any service started: a restart would fail alike
        print(f"lejon: cannot start: {error}", file=sys.stderr)
        return ExitCode.JOURNAL
    stopped = asyncio.create_task(stop.wait())
    failed = asyncio.create_task(fleet.failed())
    code: int = ExitCode.DONE
    try:
        await asyncio.wait({stopped, failed}, return_when=asyncio.FIRST_COMPLETED)
    except asyncio.CancelledError:  # the bus's TaskGroup: a task of it failed (raised on closing)
        code = ExitCode.FAILED
    if failed.done() and not failed.cancelled():
        robot, why = failed.result()
        log.error("a service of robot %s failed: %s", robot, why)
        code = ExitCode.FAILED
    elif code == ExitCode.DONE:
        log.info("signal received: stopping")
    for task in (stopped, failed):
        task.cancel()
    try:
        async with asyncio.timeout(STOP_BUDGET_S):
            try:
                await stack.aclose()
            except Exception as error:  # what a task of the bus failed with (an ExceptionGroup)
                log.error("a task of the bus failed: %r", error)
                code = ExitCode.FAILED
    except TimeoutError:
        log.error("stopping took over %.1f s: exiting hard", STOP_BUDGET_S)
        logging.shutdown()
        os._exit(code or 1)
    log.info("stopped (%s)", STOP_REASON)
    return code
