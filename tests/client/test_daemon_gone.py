"""A daemon killed mid-figure: the waiting client gets NoDaemon (the CLI exits 3), never a hang."""

import asyncio
import signal
import sys
from pathlib import Path
from typing import get_args

import pytest

from lejon_bus.client import LejonClient, NoDaemon
from lejon_bus.session import BusOptions
from schemas.drive import EventKind
from schemas.figures import Translate

ROOT = Path(__file__).resolve().parents[2]
WAIT_S = 20.0


@pytest.mark.asyncio
async def test_killing_the_daemon_ends_every_wait(endpoint: str) -> None:
    daemon = await asyncio.create_subprocess_exec(
        *[sys.executable, "-m", "services.cli.main", "run", "--listen", endpoint, "--log-level", "INFO"],
        cwd=ROOT,
        stdout=asyncio.subprocess.DEVNULL,
        stderr=asyncio.subprocess.PIPE,
    )
    try:
        options = BusOptions.for_client(connect=(endpoint,))
        async with asyncio.timeout(WAIT_S):  # until it says it runs: it imports, listens, starts
            while b"lejon.runner INFO running " not in await daemon.stderr.readline():  # type: ignore[union-attr]
                pass
        async with LejonClient("didi", options) as client:
            handle = await client.submit([Translate(20000.0)], "far")  # realtime: minutes of driving
            cli = await asyncio.create_subprocess_exec(
                *[sys.executable, "-m", "services.cli.main", "send", "translate", "10", "--wait"],
                *["--connect", endpoint],
                cwd=ROOT,
                stdout=asyncio.subprocess.PIPE,
                stderr=asyncio.subprocess.PIPE,
            )
            async with asyncio.timeout(WAIT_S):  # its first line: its path is queued behind ours
                assert (await cli.stdout.readline()).startswith(b"accepted  cmd-1 #0")  # type: ignore[union-attr]
            assert [e.kind for e in handle.events] == ["accepted", "started"]
            daemon.send_signal(signal.SIGKILL)
            with pytest.raises(NoDaemon, match="the drive-model of robot 'didi' went away"):
                await handle.finished(timeout=WAIT_S)
            async with asyncio.timeout(WAIT_S):
                _, err = await cli.communicate()
            assert cli.returncode == 3
            assert b"lejon: the drive-model of robot 'didi' went away" in err
    finally:
        if daemon.returncode is None:
            daemon.kill()
        await asyncio.wait_for(daemon.wait(), 5.0)


EVENT_KINDS = set(get_args(EventKind))


@pytest.mark.asyncio
async def test_sigterm_ends_watch_cleanly(daemon: BusOptions, endpoint: str) -> None:
    """`lejon watch` under a service manager: SIGTERM closes its session and exits 0, like Ctrl-C."""
    watch = await asyncio.create_subprocess_exec(
        *[sys.executable, "-m", "services.cli.main", "watch", "--events", "--connect", endpoint],
        cwd=ROOT,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    try:
        async with LejonClient("didi", BusOptions.for_client(connect=(endpoint,))) as client:
            async with asyncio.timeout(WAIT_S):  # submit until watch shows an event: it is subscribed
                while True:
                    handle = await client.submit([Translate(5.0)])
                    await handle.finished(timeout=WAIT_S)
                    try:
                        line = await asyncio.wait_for(watch.stdout.readline(), 0.5)  # type: ignore[union-attr]
                    except TimeoutError:
                        continue
                    assert line.split()[0].decode() in EVENT_KINDS  # watch is subscribed

                    break
        watch.send_signal(signal.SIGTERM)
        async with asyncio.timeout(5.0):
            await watch.wait()
        assert watch.returncode == 0
    finally:
        if watch.returncode is None:
            watch.kill()
            await watch.wait()
