"""`lejon estop`: this terminal is an e-stop endpoint of the robot.

It checks in four times per `--timeout`; Space (or a line `stop`) presses it, `r` (or `release`)
releases it, `q`, Ctrl-C, Ctrl-D or the end of its input press it and leave. The steerer and the
RCX brake within one time base of a press or of a missed check-in (this terminal hangs, its
network goes), without the drive-model; the robot moves again only once this endpoint has
released it and someone resumes (`lejon resume`).
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import sys
import termios
import tty
from collections.abc import AsyncIterator

from lejon_bus.client import LejonClient
from schemas.estop import EStopEvent
from services.cli.common import ExitCode, Subparsers, client_command

PRESS = {" ", "s", "stop", "press"}
RELEASE = {"r", "release"}
LEAVE = {"q", "quit", "\x03", "\x04"}


def register(sub: Subparsers) -> None:
    p = client_command(
        sub, "estop", "be an e-stop endpoint: Space stops the robot, r releases, q leaves", _estop
    )
    p.add_argument(
        "--check-in",
        dest="estop_timeout",
        type=float,
        default=1.0,
        metavar="S",
        help="the robot stops when this endpoint is silent for S s (default 1)",
    )


async def _estop(client: LejonClient, args: argparse.Namespace) -> int:
    shown = client.estop_events()
    printer = asyncio.create_task(_print_events(shown))
    try:
        async with client.estop(args.estop_timeout) as stop:
            print(
                f"e-stop   {client.client} is an endpoint of {client.keys.robot} "
                f"(silent {args.estop_timeout:g} s: stop). Space: STOP, r: release, q or Ctrl-C: stop, leave",
                flush=True,
            )
            async for key in _keys():
                if key in PRESS:
                    stop.press()
                    print("e-stop   PRESSED: the robot is stopped", flush=True)
                elif key in RELEASE:
                    stop.release()
                    print("e-stop   released here: it moves again after a resume (lejon resume)", flush=True)
                elif key in LEAVE:
                    break
        print("e-stop   pressed on the way out and left: a resume lets the robot move", flush=True)
    finally:
        printer.cancel()
    return ExitCode.DONE


async def _print_events(events: AsyncIterator[EStopEvent]) -> None:
    async for event in events:
        who = f" (held by {', '.join(event.stopped_by)})" if event.stopped_by else ""
        print(f"e-stop   {event.service} {event.kind}{who}: {event.reason}", flush=True)


async def _keys() -> AsyncIterator[str]:
    """Single keys from a terminal (cbreak: Ctrl-C still interrupts), or words from piped lines;
    ends at the end of the input."""
    loop = asyncio.get_running_loop()
    fd = sys.stdin.fileno()
    queue: asyncio.Queue[str | None] = asyncio.Queue()
    terminal = os.isatty(fd)
    saved = termios.tcgetattr(fd) if terminal else None
    if terminal:
        tty.setcbreak(fd)

    def readable() -> None:
        data = os.read(fd, 1 if terminal else 4096)
        if not data:
            queue.put_nowait(None)
            loop.remove_reader(fd)
            return
        text = data.decode(errors="replace")
        if terminal:
            queue.put_nowait(text)
        else:
            for line in text.splitlines():
                queue.put_nowait(line.strip() or " ")

    loop.add_reader(fd, readable)
    try:
        while (key := await queue.get()) is not None:
            yield key
    finally:
        with contextlib.suppress(ValueError, OSError):
            loop.remove_reader(fd)
        if saved is not None:
            termios.tcsetattr(fd, termios.TCSADRAIN, saved)
