"""A subscriber that stops reading (a raw zenoh client, SIGSTOPped) never slows the daemon's loop:
the events of 10 × 999 cancelled figures go out while the realtime RCX keeps its clock."""

from __future__ import annotations

import asyncio
import signal
import subprocess
import sys
import time
from typing import Any

import pytest

from schemas.drive import Accepted, Clear, Done
from schemas.figures import Rotate, Translate

SUBSCRIBER = """
import sys, threading, zenoh
config = zenoh.Config()
config.insert_json5("mode", '"client"')
config.insert_json5("connect/endpoints", '["%s"]')
config.insert_json5("scouting/multicast/enabled", "false")
session = zenoh.open(config)
subscriber = session.declare_subscriber("lejon/%s/drive/event/*", lambda sample: None)
print("subscribed", flush=True)
threading.Event().wait(60)  # bounded: the test stops it long before
"""


ROUNDS = 8


async def loop_lag(stop: asyncio.Event, lags: list[float], period: float = 0.01) -> None:
    """How late the loop wakes up: the daemon's services run on this very loop."""
    while not stop.is_set():
        before = time.monotonic()
        await asyncio.sleep(period)
        lags.append(time.monotonic() - before - period)


HELD_BY_ZENOH_S = 4.0
"""Below the 5 s a put with BLOCK waits before zenoh closes a link that does not read."""


@pytest.mark.asyncio
async def test_a_stalled_event_subscriber_never_delays_the_rcx_clock(in_process: Any) -> None:
    async with in_process(robot="slow", mode="realtime", seed=6) as rig:
        code = SUBSCRIBER % (rig.endpoint, "slow")
        stalled = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE)
        try:
            assert stalled.stdout is not None
            line = await asyncio.wait_for(asyncio.to_thread(stalled.stdout.readline), 15.0)
            assert line.strip() == b"subscribed"
            await asyncio.sleep(0.5)  # its subscription reaches the daemon (no event says so)
            stalled.send_signal(signal.SIGSTOP)
            assert isinstance(await rig.submit([Translate(2000.0)], "running"), Accepted)
            await rig.until("started")
            rcx, fanout = rig.running.rcx, None
            stop, lags = asyncio.Event(), []
            probe = asyncio.create_task(loop_lag(stop, lags))
            seq_before, wall_before = rcx.sample.seq, time.monotonic()
            for round_ in range(ROUNDS):  # until its socket's buffers are full (about 10 MB here)
                for i in range(10):
                    reply = await rig.submit([Rotate(90.0)] * 999, f"q{round_}-{i}")
                    assert isinstance(reply, Accepted)
                reply = await rig.control(Clear())
                assert isinstance(reply, Done) and len(reply.affected) == 10
                cancelled = 0
                async with asyncio.timeout(60.0):
                    while cancelled < 9990:
                        event = await rig.event()
                        assert event.command_id != "running", event  # the running figure goes on
                        cancelled += event.kind == "cancelled"
                fanout = rig.running.bus.fanout
                if fanout.held_s > 0:
                    break
            await asyncio.sleep(1.0)  # the clock a second on
            stop.set()
            await probe
            steps = rcx.sample.seq - seq_before
            expected = (time.monotonic() - wall_before) / rcx.time_base_s
            print(
                f"stalled subscriber, {round_ + 1} × 9,990 events: the loop at most {1000 * max(lags):.0f} "
                f"ms late; the RCX stepped {steps} times in {expected:.0f} time bases of the wall clock; "
                f"the fan-out thread was held up {fanout.held_s:.1f} s"
            )
            assert fanout.held_s > 0  # the subscriber did stall its link: this test tests something
            assert fanout.dropped == 0  # and this client lost nothing
            # a loop that waited on the subscriber waits until zenoh closes its link (5 s: it blocked
            # 5.25 s, the RCX fell 4,977 ms behind); a loaded machine's own lateness stays well below
            assert max(lags) < HELD_BY_ZENOH_S
            assert (expected - steps) * rcx.time_base_s < HELD_BY_ZENOH_S
            state = await rig.state()
            assert state.state == "MOVING" and state.current is not None
            assert state.current.command_id == "running"
        finally:
            stalled.send_signal(signal.SIGCONT)
            stalled.kill()
            stalled.wait(5)
