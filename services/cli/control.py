"""`lejon pause | resume | clear | reset-pose`: the drive-model's control requests without an argument.

One module for the four: each is the same request (`drive/control`) with another action."""

from __future__ import annotations

import argparse

from lejon_bus.client import LejonClient
from services.cli.common import Command, ExitCode, Subparsers, client_command

ACTIONS = {
    "pause": "pause the running figure (motors float)",
    "resume": "resume the paused figure",
    "clear": "drop every queued path that has not started",
    "reset-pose": "set the global pose back to (0, 0, 0)",
}


def register(sub: Subparsers) -> None:
    for name, help in ACTIONS.items():
        client_command(sub, name, help, _control(name))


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
        return ExitCode.DONE

    return run
