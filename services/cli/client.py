"""The client CLI: send, path, pause, resume, cancel, clear, state, status, reset-pose, watch.

Built on `lejon_bus.client`. Exit codes: 0 done (with `--wait`: every figure finished), 1 a figure
ended cancelled or failed (`status`: or the id is unknown; any command: the daemon answered with
an error), 2 refused (the field and the rule on stderr), 3 no daemon reachable, 4 the router refused
this client's session (user, password or TLS settings), 6 refused because another client holds the
robot's lease (who and until when on stderr).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import signal
import sys
import threading
import tomllib
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import msgspec

from lejon_bus.client import (
    DEFAULT_TIMEOUT_S,
    ClientError,
    Leased,
    LejonClient,
    LoginRefused,
    NoDaemon,
    PathHandle,
    Refused,
)
from lejon_bus.errors import InvalidInput
from lejon_bus.session import BusOptions, add_bus_arguments
from schemas.common import Pose
from schemas.drive import STATE_PAGE, DriveState, MotionEvent, MotionReport, SubmitPath
from schemas.figures import Figure
from services.cli.inspect import add_figure_arguments, figure_from_args

EXIT_OK, EXIT_NOT_FINISHED, EXIT_REFUSED, EXIT_NO_DAEMON, EXIT_LOGIN_REFUSED = 0, 1, 2, 3, 4
EXIT_LEASED = 6
"""Another client holds the lease (ExitCode.LEASED; 5 is a journal that cannot be used)."""

Command = Callable[[LejonClient, argparse.Namespace], Awaitable[int]]


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = _command(sub, "send", "queue one figure", _submit)
    p.set_defaults(prepare=lambda args: [figure_from_args(args)])
    add_figure_arguments(p)
    p.add_argument("--id", default=None, metavar="ID", help="client-chosen command id (a retry is safe)")
    _add_wait_arguments(p)

    p = _command(sub, "path", "queue a path of figures from a JSON or TOML file", _submit)
    p.set_defaults(prepare=lambda args: load_path(args.file))
    p.add_argument("file", type=Path, metavar="FILE", help="JSON list of figures, or TOML [[figures]] tables")
    p.add_argument("--id", default=None, metavar="ID", help="client-chosen command id (a retry is safe)")
    _add_wait_arguments(p)

    _command(sub, "pause", "pause the running figure (motors float)", _control("pause"))
    _command(sub, "resume", "resume the paused figure", _control("resume"))
    p = _command(sub, "cancel", "cancel one path (running or queued) or, with --all, every path", _cancel)
    which = p.add_mutually_exclusive_group(required=True)
    which.add_argument("id", nargs="?", default=None, metavar="ID")
    which.add_argument("--all", action="store_true", help="cancel the running path and clear the queue")
    _command(sub, "clear", "drop every queued path that has not started", _control("clear"))
    _command(sub, "reset-pose", "set the global pose back to (0, 0, 0)", _control("reset-pose"))

    p = _command(sub, "state", "the drive-model's state, current figure, queue and pose", _state)
    p.add_argument("--json", action="store_true")
    p.add_argument("--offset", type=int, default=0, metavar="N", help="list the queue from path N")
    p.add_argument(
        "--limit",
        type=int,
        default=STATE_PAGE,
        metavar="N",
        help=f"list N queued paths (default {STATE_PAGE})",
    )

    p = _command(
        sub, "status", "where one path is: queued, running, ended (with its outcome), unknown", _status
    )
    p.add_argument("id", metavar="ID")
    p.add_argument("--json", action="store_true")

    p = _command(sub, "watch", "one line per report and event, until Ctrl-C", _watch)
    p.add_argument("--events", action="store_true", help="only the events, no reports")
    p.add_argument("--json", action="store_true", help="JSON lines")
    p.add_argument("--count", type=int, default=None, metavar="N", help="stop after N lines")


def _command(
    sub: argparse._SubParsersAction[argparse.ArgumentParser], name: str, help: str, run: Command
) -> Any:
    p = sub.add_parser(name, help=help)
    p.add_argument("--robot", default="didi", metavar="ID", help="robot id (default didi)")
    p.add_argument(
        "--timeout", type=float, default=DEFAULT_TIMEOUT_S, metavar="S", help="reply timeout in seconds"
    )
    add_identity_argument(p)
    add_bus_arguments(p, "client")
    p.set_defaults(func=lambda args: _run(run, args))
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


def _add_wait_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--wait", action="store_true", help="wait for every figure's end; exit 0 only if all finished"
    )
    p.add_argument("--json", action="store_true", help="print the events as JSON lines")


def _run(command: Command, args: argparse.Namespace) -> int:
    """Check the input, connect, run, and map the client's errors onto exit codes."""
    args.figures = args.prepare(args) if getattr(args, "prepare", None) else []  # refused before connecting

    async def main() -> int:
        # SIGTERM leaves like Ctrl-C does: the task is cancelled, so the session closes on the way out
        task = asyncio.current_task()
        if task is not None and threading.current_thread() is threading.main_thread():
            asyncio.get_running_loop().add_signal_handler(signal.SIGTERM, task.cancel)
        async with LejonClient(
            args.robot, BusOptions.from_args(args, "client"), timeout=args.timeout, client=args.as_client
        ) as client:
            return await command(client, args)

    try:
        return asyncio.run(main())
    except Leased as error:
        print(f"lejon: refused {error.field}: {error.rule}", file=sys.stderr)
        return EXIT_LEASED
    except Refused as error:
        print(f"lejon: refused {error.field}: {error.rule}", file=sys.stderr)
        return EXIT_REFUSED
    except LoginRefused as error:
        print(f"lejon: {error} (see --zenoh-config)", file=sys.stderr)
        return EXIT_LOGIN_REFUSED
    except NoDaemon as error:
        print(f"lejon: {error} (is `lejon run` running? see --connect)", file=sys.stderr)
        return EXIT_NO_DAEMON
    except ClientError as error:  # e.g. the daemon answered with an error reply
        print(f"lejon: {error}", file=sys.stderr)
        return EXIT_NOT_FINISHED
    except KeyboardInterrupt:
        return EXIT_OK if args.command == "watch" else 130  # watch runs until Ctrl-C
    except asyncio.CancelledError:  # SIGTERM
        return EXIT_OK if args.command == "watch" else 143


# -- paths ------------------------------------------------------------------------------------------


async def _submit(client: LejonClient, args: argparse.Namespace) -> int:
    handle = await client.submit(args.figures, args.id)
    if not args.wait:
        accepted = handle.accepted
        if args.json:
            print(json.dumps({"kind": "accepted", **msgspec.to_builtins(accepted)}))
        else:
            n = accepted.figure_count
            print(
                f"accepted {accepted.command_id}: {n} figure{'s' * (n != 1)}, "
                f"queue position {accepted.queue_position}"
            )
        return EXIT_OK
    return await _wait(handle, args.json)


async def _wait(handle: PathHandle, as_json: bool) -> int:
    async for event in handle.stream():
        print(event_line(event, as_json), flush=True)
    ends = await handle.finished()
    return EXIT_OK if all(e.kind == "finished" for e in ends) else EXIT_NOT_FINISHED


def load_path(file: Path) -> list[Figure]:
    """A path file: a JSON list of figures, or TOML with a `[[figures]]` array of tables."""
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as error:
        raise InvalidInput("file", f"cannot be read ({error.strerror}: {file})") from error
    if file.suffix == ".toml":
        try:
            raw: Any = tomllib.loads(text).get("figures")
        except tomllib.TOMLDecodeError as error:
            raise InvalidInput("file", f"is not valid TOML ({error})") from error
        if raw is None:
            raise InvalidInput("figures", "missing: a TOML path file is a [[figures]] array of tables")
    else:
        try:
            raw = msgspec.json.decode(text)
        except msgspec.DecodeError as error:
            raise InvalidInput("file", f"is not valid JSON ({error})") from error
    try:  # as a SubmitPath, so that a bad value is named figures[i].field
        return msgspec.convert({"figures": raw}, SubmitPath).figures
    except msgspec.ValidationError as error:
        raise InvalidInput.from_msgspec(error) from error


# -- control and state -----------------------------------------------------------------------------


def _control(name: str) -> Command:
    async def run(client: LejonClient, args: argparse.Namespace) -> int:
        actions = {
            "pause": client.pause,
            "resume": client.resume,
            "clear": client.clear,
            "reset-pose": client.reset_pose,
        }
        done = await actions[name]()
        affected = f": {', '.join(done.affected)}" if done.affected else ""
        print(f"{name} done, state {done.state}{affected}")
        return EXIT_OK

    return run


async def _cancel(client: LejonClient, args: argparse.Namespace) -> int:
    done = await (client.cancel(all=True) if args.all else client.cancel(args.id))
    print(f"cancelled {', '.join(done.affected) or 'nothing'}, state {done.state}")
    return EXIT_OK


async def _state(client: LejonClient, args: argparse.Namespace) -> int:
    state = await client.state(args.offset, args.limit)
    print(json.dumps(msgspec.to_builtins(state)) if args.json else state_text(state))
    return EXIT_OK


async def _status(client: LejonClient, args: argparse.Namespace) -> int:
    """Exit 0 for a path that is queued, running or ended with every figure finished; 1 otherwise."""
    status = await client.status(args.id)
    if args.json:
        print(json.dumps(msgspec.to_builtins(status)))
    else:
        where = f", queue position {status.queue_position}" if status.queue_position is not None else ""
        count = (
            f": {len(status.terminal)} of {status.figure_count} figures ended" if status.figure_count else ""
        )
        print(f"{status.command_id} {status.status}{count}{where}")
        for event in status.terminal:
            print(event_line(event, False))
    if status.status == "unknown" or any(e.kind != "finished" for e in status.terminal):
        return EXIT_NOT_FINISHED
    return EXIT_OK


def state_text(state: DriveState) -> str:
    alive = {"steerer": state.steerer_alive, "rcx": state.rcx_alive}
    presence = ", ".join(f"{name} {'alive' if up else 'absent'}" for name, up in alive.items())
    lines = [f"state    {state.state}  ({presence})"]
    if state.current is not None:
        current = state.current
        by = f"  by {current.client}" if current.client else ""
        lines.append(
            f"current  {current.command_id} #{current.figure_index} {figure_text(current.figure)}{by}"
        )
    if state.queued_paths:
        last = state.queue_offset + len(state.queue)
        lines.append(
            f"queue    {state.queued_paths} paths, {state.queued_figures} figures waiting "
            f"(limit {state.queue_limit}); paths {state.queue_offset + 1}-{last} listed"
        )
    for path in state.queue:
        more = f", ... ({path.figure_count} figures)" if path.figure_count > len(path.figures) else ""
        by = f"  by {path.client}" if path.client else ""
        lines.append(
            f"queued   {path.command_id}: {', '.join(figure_text(f) for f in path.figures)}{more}{by}"
        )
    doubt = ""
    if state.pose_uncertain:
        bound = f" by up to {state.pose_uncertainty_cm:.1f} cm" if state.pose_uncertainty_cm else ""
        doubt = f"  uncertain{bound} (reset-pose once measured)"
    lines.append(f"pose     {pose_text(state.pose)}  (local {pose_text(state.local_pose)}){doubt}")
    if state.lease is not None:
        lease = state.lease
        lines.append(
            f"lease    held by {lease.holder or 'an anonymous client'} until {lease.until} "
            f"({lease.expires_in_s:.1f} s more; on lapse: {lease.on_lapse})"
        )
    if state.stopped:
        held = f"held by {', '.join(state.estop)}" if state.estop else "released: a resume lets it move"
        lines.append(f"e-stop   STOPPED ({held})")
    return "\n".join(lines)


# -- watch ------------------------------------------------------------------------------------------


async def _watch(client: LejonClient, args: argparse.Namespace) -> int:
    stream = client.events() if args.events else client.activity()
    printed = 0
    async for message in stream:
        print(event_line(message, args.json), flush=True)
        printed += 1
        if printed == args.count:
            break
    return EXIT_OK


# -- formatting ------------------------------------------------------------------------------------


def wrapped_deg(theta_deg: float) -> float:
    """A heading as a compass reads it, in (-180°, 180°]."""
    wrapped = (theta_deg + 180.0) % 360.0 - 180.0
    return 180.0 if wrapped == -180.0 else wrapped


def heading_text(theta_deg: float) -> str:
    """The wrapped heading; the whole turns of the unwrapped one beside it (as the page says)."""
    turns = int(theta_deg / 360.0)
    counted = f" ({turns:+d} turn{'s' if abs(turns) > 1 else ''})" if turns else ""
    return f"θ {wrapped_deg(theta_deg):8.2f}°{counted}"


def pose_text(pose: Pose) -> str:
    return f"x {pose.x_cm:8.2f} cm  y {pose.y_cm:8.2f} cm  {heading_text(pose.theta_deg)}"


def figure_text(figure: Figure) -> str:
    fields = msgspec.to_builtins(figure)
    kind = fields.pop("type")
    return f"{kind}({', '.join(f'{k}={v:g}' for k, v in fields.items() if v is not None)})"


def event_line(message: MotionEvent | MotionReport, as_json: bool) -> str:
    """One line per event or report; JSON lines carry `kind` (`report` for reports)."""
    if as_json:
        data = msgspec.to_builtins(message)
        if isinstance(message, MotionReport):
            data = {"kind": "report", **data}
        return json.dumps(data)
    if isinstance(message, MotionReport):
        m = message
        return (
            f"report    {m.command_id} #{m.figure_index} t{m.time_base:<4} {m.state:6} "
            f"global {pose_text(m.global_pose)}  lateral {m.lateral_error_cm:+.2f} cm"
        )
    reason = f"  ({message.reason})" if message.reason else ""
    by = f"  by {message.client}" if message.client else ""
    return (
        f"{message.kind:9} {message.command_id} #{message.figure_index}  "
        f"local {pose_text(message.pose)}  global {pose_text(message.global_pose)}{by}{reason}"
    )
