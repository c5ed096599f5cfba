"""`lejon web`: watch and drive robots from a browser (services.web), beside `lejon run`.

Exit codes as the other clients: 0 stopped by Ctrl-C or SIGTERM, 2 bad input (the field and the
rule on stderr), 3 the bus refuses the login or the HTTP address cannot be bound. Started before
any daemon, it waits for one (start order does not matter).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import logging
import os
import signal
import sys

import zenoh

from lejon_bus.bridge import Bus
from lejon_bus.client import NoDaemon, default_identity, why_not_joined
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import check_robot
from lejon_bus.session import BusOptions
from services.cli.common import ExitCode, Subparsers, add_bus_arguments, add_identity_argument, bus_options
from services.web.server import WebServer, is_loopback

DEFAULT_LISTEN = "127.0.0.1:8080"
TOKEN_ENV = "LEJON_WEB_TOKEN"
JOIN_RETRY_S = 1.0
"""How often `lejon web` tries to join the bus while no daemon is up."""


def register(sub: Subparsers) -> None:
    p = sub.add_parser("web", help="watch and drive robots from a browser, live")
    p.add_argument(
        "--listen",
        dest="http_listen",
        default=DEFAULT_LISTEN,
        metavar="HOST:PORT",
        help=f"HTTP address of the page (default {DEFAULT_LISTEN}; port 0: a free one)",
    )
    which = p.add_mutually_exclusive_group()
    which.add_argument("--robots", default=None, metavar="ID,...", help="these robots only")
    which.add_argument("--all", action="store_true", help="every robot whose services show up (default)")
    p.add_argument(
        "--token",
        default=os.environ.get(TOKEN_ENV),
        help=f"the controls require it (?token=... or header X-Lejon-Token); default ${TOKEN_ENV}",
    )
    p.add_argument(
        "--insecure",
        action="store_true",
        help="listen beyond loopback without --token: anyone who reaches the address may drive",
    )
    add_identity_argument(p)
    p.add_argument("--timeout", type=float, default=2.0, metavar="S", help="reply timeout of a query")
    p.add_argument("--log-level", default="WARNING", choices=["DEBUG", "INFO", "WARNING", "ERROR"])
    add_bus_arguments(p, "client", listen_flag="--zenoh-listen")
    p.set_defaults(func=run)


def parse_listen(text: str) -> tuple[str, int]:
    """`HOST:PORT` (IPv6 in brackets) → (host, port)."""
    host, sep, port = text.rpartition(":")
    host = host[1:-1] if host.startswith("[") and host.endswith("]") else host
    if not sep or not host or not port.isdigit() or int(port) > 65535:
        raise InvalidInput("listen", f"must be HOST:PORT with a port from 0 to 65535, got {text!r}")
    return host, int(port)


def parse_robots(text: str | None) -> list[str] | None:
    if text is None:
        return None
    robots = [r.strip() for r in text.split(",") if r.strip()]
    if not robots:
        raise InvalidInput("robots", "must name at least one robot id (or use --all)")
    return [check_robot(r) for r in robots]


def run(args: argparse.Namespace) -> int:
    logging.basicConfig(level=args.log_level, stream=sys.stderr, format="%(name)s %(levelname)s %(message)s")
    host, port = parse_listen(args.http_listen)
    robots = parse_robots(args.robots)
    if args.token is not None and not args.token:
        raise InvalidInput("token", "must not be empty")
    if not is_loopback(host) and args.token is None:
        if not args.insecure:
            raise InvalidInput(
                "token",
                f"required to listen on {host} beyond loopback (--token or ${TOKEN_ENV}), or say "
                "--insecure to let anyone who reaches this address drive the robots",
            )
        print(
            f"lejon web: warning: listening on {host} beyond loopback without --token (--insecure): "
            "anyone who reaches this address can drive the robots",
            file=sys.stderr,
        )
    try:
        return asyncio.run(_serve(args, host, port, robots))
    except KeyboardInterrupt:
        return ExitCode.DONE


async def _serve(args: argparse.Namespace, host: str, port: int, robots: list[str] | None) -> int:
    stop = asyncio.Event()
    loop = asyncio.get_running_loop()
    for sig in (signal.SIGINT, signal.SIGTERM):
        loop.add_signal_handler(sig, stop.set)
    bus = await _join(bus_options(args, "client"), stop)
    if bus is None:
        return ExitCode.NO_DAEMON if not stop.is_set() else ExitCode.DONE
    async with bus:
        client = args.as_client or default_identity(bus_options(args, "client"))
        server = WebServer(
            bus,
            robots,
            token=args.token,
            timeout=args.timeout,
            loopback_only=is_loopback(host),
            client=client,
        )
        try:
            bound_host, bound_port = await server.start(host, port)
        except OSError as error:
            print(f"lejon: cannot listen on {host}:{port}: {error.strerror}", file=sys.stderr)
            await server.close()
            return ExitCode.NO_DAEMON
        shown = f"[{bound_host}]" if ":" in bound_host else bound_host
        which = ", ".join(robots) if robots else "every robot on the bus"
        guard = " (controls need ?token=...)" if args.token else ""
        print(f"lejon web: http://{shown}:{bound_port}/ showing {which}{guard}", flush=True)
        try:
            await stop.wait()
        finally:
            await server.close()
    return ExitCode.DONE


async def _join(options: BusOptions, stop: asyncio.Event) -> Bus | None:
    """The bus, once a daemon (or router) is there to join: started first, `lejon web` waits for
    it, saying so once. None on a refused login (said on stderr) or when stopped while waiting."""
    said = False
    while not stop.is_set():
        try:
            return await Bus.open(options)
        except zenoh.ZError as error:
            why = await why_not_joined(options, error)
            if not isinstance(why, NoDaemon):
                print(f"lejon: cannot join the bus: {why}", file=sys.stderr)
                return None
            if not said:
                print(f"lejon web: waiting: {why} (start `lejon run`)", file=sys.stderr, flush=True)
                said = True
        with contextlib.suppress(TimeoutError):
            await asyncio.wait_for(stop.wait(), JOIN_RETRY_S)
    return None
