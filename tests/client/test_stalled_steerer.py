"""A steerer whose loop hangs keeps its liveliness token (ZENOH-NOTES): the drive-model's watchdog
still ends the figure with `failed`, so a waiting client never waits forever."""

import pytest

from lejon_bus.bridge import Bus
from lejon_bus.client import LejonClient
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.figures import Translate
from services.daemon import running_services


@pytest.mark.asyncio
async def test_a_hung_steerer_fails_the_figure_after_the_stall_timeout(endpoint: str) -> None:
    daemon = BusOptions.for_daemon(listen=(endpoint,))
    client_options = BusOptions.for_client(connect=(endpoint,))
    async with running_services(
        "didi", "didi", "drive-model,rcx-sim", mode="realtime", bus=daemon, stall_timeout_s=0.5
    ):
        hung = await Bus.open(client_options)  # holds the steerer's token and answers nothing
        try:
            hung.declare_token(Keys("didi").alive("steerer"))
            async with LejonClient("didi", client_options) as client:
                # queued until the drive-model sees the (hung) steerer and the RCX, then started
                handle = await client.submit([Translate(50.0), Translate(10.0)])
                ends = await handle.finished(timeout=10.0)
        finally:
            await hung.close()
    assert [(e.kind, e.figure_index) for e in ends] == [("failed", 0), ("cancelled", 1)]
    assert ends[0].reason == "no odometry for 0.5 s while moving (steerer or RCX stalled)"
    assert ends[1].reason == "figure 0 failed: " + ends[0].reason
