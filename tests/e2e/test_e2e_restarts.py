"""Issue 9, finding 4 over a real zenoh session: a rcx-sim killed with SIGKILL and restarted counts
from sample 0 again under a new boot epoch; the steerer takes it as the new baseline at once, so
the next figure runs (it used to fail with `no odometry for 2 s` for as long as the old one had run)."""

from __future__ import annotations

import asyncio
import time
from pathlib import Path
from typing import Any

import pytest
from test_e2e_processes import exit_code, listening

from schemas.drive import Accepted
from schemas.figures import Translate


async def gone(watch: Any, timeout: float = 10.0) -> None:
    """Until the watched liveliness token goes away."""
    try:
        async with asyncio.timeout(timeout):
            while (await watch.get(timeout)).alive:
                pass
    finally:
        await watch.close()


@pytest.mark.asyncio
async def test_a_restarted_rcx_sim_runs_the_next_figure(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    common = ("--mode", "lockstep", "--robot", "e1", "--log-level", "INFO")  # fast: many samples soon
    daemon.start("services", tmp_path, "--services", "drive-model,steerer", "--listen", endpoint, *common)
    await listening(endpoint)
    rcx = daemon.start("rcx-sim", tmp_path, "--services", "rcx-sim", "--connect", endpoint, *common)
    async with client_at("e1", endpoint) as rig:
        await rig.ready()
        assert isinstance(await rig.submit([Translate(200.0)], "before"), Accepted)
        (end,) = await rig.terminals(1)
        assert end.kind == "finished" and end.seq is not None and end.seq > 30  # the old clock ran on
        watch = rig.client.watch_alive(rig.keys.alive("rcx-sim"))
        rcx.kill()  # SIGKILL: no goodbye
        assert await exit_code(rcx, 5.0) == -9
        await gone(watch)
        daemon.start("rcx-sim-2", tmp_path, "--services", "rcx-sim", "--connect", endpoint, *common)
        await rig.ready()
        start = time.monotonic()
        assert isinstance(await rig.submit([Translate(20.0)], "after"), Accepted)
        while (await rig.reports.get(5.0)).command_id != "after":  # the first figure's are still queued
            pass
        to_report = time.monotonic() - start
        (end,) = await rig.terminals(1)
        assert (end.kind, end.command_id) == ("finished", "after"), end.reason
        assert end.pose.x_cm > 15.0
    print(f"restarted rcx-sim: first report of the next figure {to_report * 1000:.0f} ms after its submit")
    assert "the RCX restarted (boot epoch" in daemon.log("services")
