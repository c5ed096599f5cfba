"""What the command modules share: the exit codes, the figure and bus arguments, and how a client
command connects to the daemon and turns the client's errors into exit codes."""

from __future__ import annotations

import argparse
import asyncio
import enum
import signal
import sys
import threading
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any, TypeAlias

import msgspec

from lejon_bus.client import (
    DEFAULT_TIMEOUT_S,
    ClientError,
    Leased,
    LejonClient,
    LoginRefused,
    NoDaemon,
    Refused,
)
from lejon_bus.errors import InvalidInput
from lejon_bus.session import DEFAULT_ENDPOINT, MODES, BusOptions, BusRole
from schemas.figures import Curve, Figure, Goto, Rotate, Translate

Subparsers: TypeAlias = "argparse._SubParsersAction[argparse.ArgumentParser]"


class ExitCode(enum.IntEnum):
    """`lejon`'s exit codes, a contract for scripts (docs: the CLI guide)."""

    DONE = 0
    """Done; with `--wait`: every figure finished."""
    FAILED = 1
    """A figure ended cancelled or failed, a run did not finish, or the daemon answered an error."""
    REFUSED = 2
    """Refused input: the field and the rule on stderr, nothing changed."""
    NO_DAEMON = 3
    """No daemon reachable."""
    LOGIN_REFUSED = 4
    """The router refused this client's session (user, password or TLS settings)."""
    JOURNAL = 5
    """The drive-model's journal cannot be used (damaged, unreadable, unwritable): a restart would
    fail the same way (`lejon journal check|repair`; `RestartPreventExitStatus=5` in deploy/systemd)."""
    LEASED = 6
    """Refused because another client holds the robot's lease (who and until when on stderr)."""
    INTERRUPTED = 130
    """Ctrl-C, as a shell reports SIGINT."""
    PIPE_CLOSED = 141
    """The reader of stdout went away (`lejon send ... --json | head -1`): 128 + SIGPIPE, as a
    shell reports a tool that the signal ended."""
    TERMINATED = 143
    """SIGTERM, as a shell reports it."""


# -- figures ---------------------------------------------------------------------------------------


def add_figure_arguments(p: argparse.ArgumentParser) -> None:
    """`translate DIST | rotate ANGLE | curve RADIUS ANGLE | goto X Y [THETA] [--power P]`, shared by
    several commands."""
    p.add_argument("figure", choices=["translate", "rotate", "curve", "goto"])
    p.add_argument("values", nargs="+", type=float, metavar="VALUE")
    p.add_argument("--power", type=int, default=None, metavar="P")


def figure_from_args(args: argparse.Namespace) -> Figure:
    """Build a figure from the command line; a wrong count or value names the field."""
    need = {
        "translate": ["distance_cm"],
        "rotate": ["angle_deg"],
        "curve": ["radius_cm", "angle_deg"],
        "goto": ["x_cm", "y_cm", "theta_deg"],
    }[args.figure]
    optional = 1 if args.figure == "goto" else 0
    if not len(need) - optional <= len(args.values) <= len(need):
        count = f"{len(need) - optional} or {len(need)}" if optional else f"{len(need)}"
        raise InvalidInput(args.figure, f"takes {count} value(s): {' '.join(need)}")
    values = dict(zip(need, args.values, strict=False))
    kinds: dict[str, type[Figure]] = {"translate": Translate, "rotate": Rotate, "curve": Curve, "goto": Goto}
    kind = kinds[args.figure]
    try:
        return msgspec.convert({**values, "power": args.power}, kind)
    except msgspec.ValidationError as error:
        raise InvalidInput.from_msgspec(error) from error


# -- the bus ---------------------------------------------------------------------------------------


def add_bus_arguments(parser: argparse.ArgumentParser, role: BusRole, listen_flag: str = "--listen") -> None:
    """The bus options of every command that joins the bus; read back with `bus_options`.
    `listen_flag`: another name for the zenoh `--listen` where a command's own `--listen` is not
    zenoh's (e.g. `lejon web --listen HOST:PORT` for HTTP, `--zenoh-listen EP` for zenoh)."""
    group = parser.add_argument_group("bus (zenoh)")
    if role == "daemon":
        listen_help = f"endpoint to listen on (repeatable; default {DEFAULT_ENDPOINT})"
        connect_help = "endpoint of another peer or router to connect to (repeatable)"
        mode_help = "zenoh mode (default peer)"
    else:
        listen_help = "endpoint to listen on (repeatable; rarely needed by a client)"
        connect_help = f"endpoint of the daemon or a router (repeatable; default {DEFAULT_ENDPOINT})"
        mode_help = "zenoh mode (default client)"
    group.add_argument("--connect", action="append", metavar="EP", help=connect_help)
    group.add_argument(listen_flag, dest="listen", action="append", metavar="EP", help=listen_help)
    group.add_argument("--zenoh-mode", choices=MODES, default=None, help=mode_help)
    group.add_argument(
        "--zenoh-config", type=Path, default=None, metavar="FILE", help="zenoh json5 config file (the base)"
    )


def bus_options(args: argparse.Namespace, role: BusRole) -> BusOptions:
    """The options `add_bus_arguments` added, as BusOptions of `role`."""
    return BusOptions(
        role=role,
        mode=args.zenoh_mode,
        connect=tuple(args.connect or ()),
        listen=tuple(args.listen or ()),
        config_file=args.zenoh_config,
    )


# -- client commands -------------------------------------------------------------------------------

Command = Callable[[LejonClient, argparse.Namespace], Awaitable[int]]


def client_command(sub: Subparsers, name: str, help: str, run: Command) -> argparse.ArgumentParser:
    """A command that drives the daemon through LejonClient: --robot, --timeout, the bus options."""
    p = sub.add_parser(name, help=help)
    p.add_argument("--robot", default="didi", metavar="ID", help="robot id (default didi)")
    p.add_argument(
        "--timeout", type=float, default=DEFAULT_TIMEOUT_S, metavar="S", help="reply timeout in seconds"
    )
    add_identity_argument(p)
    add_bus_arguments(p, "client")
    p.set_defaults(func=lambda args: run_client(run, args))
    return p


def add_identity_argument(p: argparse.ArgumentParser) -> None:
    """`--as NAME`: who asks (default $LEJON_CLIENT, the zenoh user of a login, or user@host)."""
    p.add_argument(
        "--as",
        dest="as_client",
        default=None,
        metavar="NAME",
        help="act as this client (default $LEJON_CLIENT, the router login's user, or user@host)",
    )


def run_client(command: Command, args: argparse.Namespace) -> int:
    """Check the input, connect, run, and map the client's errors onto exit codes."""
    prepare: Any = getattr(args, "prepare", None)
    args.figures = prepare(args) if prepare else []  # refused before connecting

    async def main() -> int:
        # SIGTERM leaves like Ctrl-C does: the task is cancelled, so the session closes on the way out
        task = asyncio.current_task()
        if task is not None and threading.current_thread() is threading.main_thread():
            asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, task.cancel)
        async with LejonClient(
            args.robot, bus_options(args, "client"), timeout=args.timeout, client=args.as_client
        ) as client:
            return await command(client, args)

    try:
        return asyncio.run(main())
    except ClientError as error:
        return client_exit(error)
    except KeyboardInterrupt:
        return ExitCode.DONE if args.command == "watch" else ExitCode.INTERRUPTED  # watch runs until Ctrl-C
    except asyncio.CancelledError:  # SIGTERM
        return ExitCode.DONE if args.command == "watch" else ExitCode.TERMINATED


def client_exit(error: ClientError) -> ExitCode:
    """Say on stderr what went wrong with the daemon (LejonClient's error), and the exit code for it."""
    if isinstance(error, Leased):
        print(f"lejon: refused {error.field}: {error.rule}", file=sys.stderr)
        return ExitCode.LEASED
    if isinstance(error, Refused):
        print(f"lejon: refused {error.field}: {error.rule}", file=sys.stderr)
        return ExitCode.REFUSED
    if isinstance(error, LoginRefused):
        print(f"lejon: {error} (see --zenoh-config)", file=sys.stderr)
        return ExitCode.LOGIN_REFUSED
    if isinstance(error, NoDaemon):
        print(f"lejon: {error} (is `lejon run` running? see --connect)", file=sys.stderr)
        return ExitCode.NO_DAEMON
    print(f"lejon: {error}", file=sys.stderr)  # e.g. the daemon answered with an error reply
    return ExitCode.FAILED
