"""A client whose link is cut for longer than the lease (the router's drive-model token goes for
it) while its path finishes: once the link is back, `send --wait` reports the path finished
(exit 0, not 3 "went away") and `watch --events` prints the `finished` it missed, once: the
client asks `status` for what it missed. The link is a fault proxy (`faultproxy.py`)."""

from __future__ import annotations

import asyncio
import socket
import sys
from asyncio.subprocess import PIPE, STDOUT
from pathlib import Path
from typing import Any

import pytest
from faultproxy import fault_proxy

from lejon_bus.client import LejonClient
from lejon_bus.keys import SERVICES, Keys
from lejon_bus.session import BusOptions
from schemas.drive import MotionEvent
from services.daemon import running_services

LEASE = {"transport/link/tx/lease": "2000"}
"""The daemon's lease: the client's session drops its link 2 s into a silent cut (zenoh's 10 s
default would make the test 8 s longer)."""
CUT_S = 5.0
WAIT_S = 30.0
ROOT = Path(__file__).resolve().parents[2]


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


class Cli:
    """`lejon ARGV` as a process: its lines as they come, its exit code; killed if it outlives the test."""

    def __init__(self, process: asyncio.subprocess.Process) -> None:
        self.process = process
        self.lines: list[str] = []
        self.reading = asyncio.create_task(self._read())

    @classmethod
    async def start(cls, *argv: str) -> Cli:
        process = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "services.cli.main", *argv, cwd=ROOT, stdout=PIPE, stderr=STDOUT
        )
        return cls(process)

    async def _read(self) -> None:
        assert self.process.stdout is not None
        async for line in self.process.stdout:
            self.lines.append(line.decode().rstrip("\n"))

    async def exit_code(self) -> int:
        try:
            async with asyncio.timeout(WAIT_S):
                await self.reading
                return await self.process.wait()
        finally:
            if self.process.returncode is None:
                self.process.kill()
                await self.process.wait()
            print("\n".join(self.lines))


async def until(check: Any, timeout: float = WAIT_S) -> None:
    async with asyncio.timeout(timeout):
        while not check():
            await asyncio.sleep(0.05)


@pytest.mark.asyncio
async def test_a_path_that_finishes_during_a_link_cut_is_reported_finished() -> None:
    endpoint = free_endpoint()
    daemon = BusOptions.for_daemon(listen=(endpoint,), extra=LEASE)
    async with (
        running_services("didi", mode="realtime", seed=4, bus=daemon),
        fault_proxy(endpoint) as proxy,
        LejonClient("didi", BusOptions.for_client(connect=(endpoint,))) as direct,
    ):
        watch = direct.bus.watch_alive(Keys("didi").alive_all)
        present: set[str] = set()
        async with asyncio.timeout(WAIT_S):
            while not set(SERVICES) <= present:
                change = await watch.get(WAIT_S)
                present.add(change.key.rsplit("/", 1)[-1])
        await watch.close()
        far = ["--connect", proxy.endpoint]
        async with LejonClient("didi", BusOptions.for_client(connect=(proxy.endpoint,))) as behind:
            feed = behind.event_feed()  # what `lejon watch --events` prints
            sender = await Cli.start("send", "translate", "20", "--id", "cut", "--wait", *far)
            fed: list[MotionEvent] = []
            async with asyncio.timeout(WAIT_S):  # the sender's path drives: cut the link now
                while (event := await feed.__anext__()).kind != "started":
                    fed.append(event)
                fed.append(event)
            await until(lambda: any(line.startswith("started   cut #0") for line in sender.lines))
            events = direct.events()
            cut = asyncio.create_task(proxy.cut(CUT_S, silent=True))
            async with asyncio.timeout(WAIT_S):
                async for event in events:
                    if event.command_id == "cut" and event.kind == "finished":
                        break
            assert not cut.done(), "the path finished while the link was cut"
            await events.close()
            await cut
            assert await sender.exit_code() == 0
            async with asyncio.timeout(WAIT_S):  # the feed asked `status` for the `finished` it missed
                fed.append(await feed.__anext__())
            assert feed._queue.empty()
    assert [(e.kind, e.command_id) for e in fed] == [
        ("accepted", "cut"),
        ("started", "cut"),
        ("finished", "cut"),
    ]
    assert any(line.startswith("finished  cut #0") for line in sender.lines), sender.lines
