"""A journal write that fails refuses the submit with "disk full at DIR" and changes nothing: no
`accepted`, nothing queued or started, the id free; once there is room the same submit goes
through. The disk is a tiny tmpfs (as root; the test skips, saying so, where it cannot mount)."""

from __future__ import annotations

import contextlib
import errno
import os
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest

from schemas.drive import Accepted, PathStatus, Rejected, StatusReply, StatusRequest
from schemas.figures import Translate

TMPFS_BYTES = 512 * 1024


@contextlib.contextmanager
def tiny_tmpfs(where: Path) -> Iterator[Path]:
    """A 512 KiB tmpfs at `where` (root only: `mount -t tmpfs`); skips the test when it cannot."""
    where.mkdir()
    if os.geteuid() != 0:
        pytest.skip("needs root to mount a tiny tmpfs")
    done = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", f"size={TMPFS_BYTES}", "tmpfs", str(where)], capture_output=True
    )
    if done.returncode != 0:
        pytest.skip(f"cannot mount a tmpfs here: {done.stderr.decode().strip()}")
    try:
        yield where
    finally:
        subprocess.run(["umount", "-l", str(where)], check=False)


def fill(directory: Path) -> Path:
    """Write a file until the file system is full (ENOSPC); returns it."""
    filler = directory / "filler"
    with filler.open("wb", buffering=0) as out:
        try:
            while True:
                out.write(b"\0" * 4096)
        except OSError as error:
            assert error.errno == errno.ENOSPC, error
    return filler


async def refused_without_change(rig: Any, directory: Path) -> None:
    reply = await rig.submit([Translate(20.0)], "full")
    assert isinstance(reply, Rejected), reply
    assert reply.field == "journal"
    assert f"disk full at {directory}" in reply.rule and "the path was not accepted" in reply.rule
    state = await rig.state()
    assert (state.state, state.current, state.queue, state.queued_paths) == ("IDLE", None, [], 0)
    status: StatusReply = await rig.ask(rig.keys.status, StatusRequest("full"), StatusReply)
    assert status == PathStatus("full", "unknown")
    anonymous = await rig.submit([Translate(20.0)])
    assert isinstance(anonymous, Rejected) and anonymous.field == "journal"
    with pytest.raises(TimeoutError):  # no `accepted` (nor anything else) went out
        await rig.event(timeout=0.5)


async def accepted_again(rig: Any) -> None:
    reply = await rig.submit([Translate(20.0)], "full")
    assert isinstance(reply, Accepted) and reply.queue_position == 0
    (end,) = await rig.terminals(1)
    assert (end.kind, end.command_id) == ("finished", "full")
    anonymous = await rig.submit([Translate(5.0)])
    assert isinstance(anonymous, Accepted) and anonymous.command_id == "cmd-1"  # the refusals took no id


@pytest.mark.asyncio
async def test_a_full_file_system_refuses_the_submit_and_changes_nothing(
    in_process: Any, tmp_path: Path
) -> None:
    with tiny_tmpfs(tmp_path / "state") as state_dir:
        async with in_process(mode="lockstep", seed=3, state_dir=state_dir) as rig:
            filler = fill(state_dir)
            await refused_without_change(rig, state_dir)
            filler.unlink()
            await accepted_again(rig)
