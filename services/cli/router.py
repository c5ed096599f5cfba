"""`lejon router`: a bare zenoh router, the meeting point of a fleet's processes across machines.

It joins no service and serves no key: robots' processes (`lejon run --robots ...`) and clients
connect to it in client mode. There is no zenohd on PyPI; a Python session in router mode does
the job. Runs until SIGINT/SIGTERM (exit 0); exit 3 when it cannot listen.
"""

from __future__ import annotations

import argparse
import dataclasses
import signal
import sys
import threading

import zenoh

from lejon_bus.session import open_session
from services.cli.common import ExitCode, Subparsers, add_bus_arguments, bus_options


def register(sub: Subparsers) -> None:
    p = sub.add_parser("router", help="run a bare zenoh router (a fleet's processes connect to it)")
    add_bus_arguments(p, "daemon")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    options = bus_options(args, "daemon")
    if options.mode is None and options.config_file is None:
        options = dataclasses.replace(options, mode="router")
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    try:
        session = open_session(options)
    except zenoh.ZError as error:
        print(f"lejon: cannot start the router: {str(error).split(' at /')[0]}", file=sys.stderr)
        return ExitCode.NO_DAEMON
    try:
        stop.wait()
    finally:
        session.close()  # type: ignore[no-untyped-call]
    return ExitCode.DONE
