"""A steerer process stopped (SIGSTOP) for 2 s at full speed keeps its liveliness token; the RCX's
deadman brakes the motors. The figure fails for the true cause, "the steerer stopped answering",
not as a stall of wheels that stood braked, and the robot serves again once the steerer runs."""

from __future__ import annotations

import asyncio
import signal
import time
from pathlib import Path
from typing import Any

import pytest
from test_e2e_processes import listening

from schemas.figures import Translate


@pytest.mark.asyncio
async def test_a_stopped_steerer_fails_the_figure_saying_so(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    common = ("--mode", "realtime", "--robot", "s1", "--seed", "2")
    daemon.start("services", tmp_path, "--services", "drive-model,rcx-sim", "--listen", endpoint, *common)
    await listening(endpoint)
    steerer = daemon.start("steerer", tmp_path, "--services", "steerer", "--connect", endpoint, *common)
    async with client_at("s1", endpoint) as rig:
        await rig.ready()
        for attempt in range(5):  # a steerer process just started may be slow to answer at first
            await rig.submit([Translate(5.0)], f"warm-{attempt}")
            (warm,) = await rig.terminals(1)
            if warm.kind == "finished":
                break
        await rig.submit([Translate(2000.0, power=7)], "stopped")
        while (await rig.reports.get(10.0)).pose.x_cm < 10.0:  # it drives
            pass
        steerer.send_signal(signal.SIGSTOP)
        stopped_at = time.monotonic()
        try:
            failed = await rig.until("failed", timeout=5.0)
        finally:  # a stop of 2 s in all, as a debugger or an overloaded machine would hold it
            await asyncio.sleep(max(0.0, 2.0 - (time.monotonic() - stopped_at)))
            steerer.send_signal(signal.SIGCONT)
        assert failed.command_id == "stopped"
        assert failed.reason.startswith(
            "the steerer stopped answering: the RCX's deadman says no motor command"
        )
        assert "wheels did not move" not in failed.reason
        await rig.submit([Translate(10.0)], "after")  # the steerer runs again: the robot serves
        end = await rig.until("finished", timeout=15.0)
        assert end.command_id == "after", end
