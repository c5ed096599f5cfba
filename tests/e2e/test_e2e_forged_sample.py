"""One forged sensor sample (seq + 10⁹, the same boot epoch) over zenoh: refused loudly by the
steerer, whose real stream goes on; the running and every later figure finish."""

from __future__ import annotations

import logging
from typing import Any

import msgspec
import pytest

from lejon_bus.codec import encode
from schemas.figures import Rotate, Translate
from schemas.rcx import SensorSample


@pytest.mark.asyncio
async def test_a_forged_sample_far_ahead_is_refused_and_figures_go_on(
    in_process: Any, caplog: pytest.LogCaptureFixture
) -> None:
    async with in_process(robot="forge", mode="realtime", seed=8) as rig:
        samples = rig.client.subscribe(rig.keys.sensors, SensorSample)
        await rig.submit([Translate(60.0)], "during")
        await rig.reports.get(5.0)  # it runs
        latest = await samples.get(2.0)
        while (newer := samples.get_nowait()) is not None:
            latest = newer
        forged = msgspec.structs.replace(latest, seq=latest.seq + 10**9)
        with caplog.at_level(logging.WARNING, logger="lejon.steerer"):
            rig.inject(rig.keys.sensors, encode(forged))
            finished = await rig.until("finished", timeout=20.0)
        assert finished.command_id == "during"
        assert rig.running.steerer.gate.refused == 1
        assert any(f"sample {forged.seq} refused" in r.getMessage() for r in caplog.records)
        await rig.submit([Rotate(90.0), Translate(20.0)], "after")
        ends = await rig.terminals(2, timeout=20.0)
        assert [(e.command_id, e.kind) for e in ends] == [("after", "finished")] * 2
