"""Every event of a path submitted through LejonClient reaches its handle,
however many paths are in flight (it used to keep the events of only 256 unclaimed paths)."""

import asyncio

import pytest

from lejon_bus import client as client_module
from lejon_bus.bridge import Bus
from lejon_bus.client import EventsLost, LejonClient, PathHandle
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.common import Pose
from schemas.drive import Accepted, MotionEvent, Rejected, SubmitPath
from schemas.figures import Rotate

IN_FLIGHT = 600
WAIT_S = 30.0


async def accepted(handle: PathHandle) -> None:
    async for event in handle.stream(WAIT_S):
        if event.kind == "accepted":
            return


@pytest.mark.asyncio
@pytest.mark.parametrize("named", [False, True], ids=["daemon-ids", "client-ids"])
async def test_hundreds_of_paths_in_flight_each_get_their_accepted_event(
    daemon: BusOptions, named: bool
) -> None:
    async with LejonClient("didi", daemon, timeout=WAIT_S) as client, LejonClient("didi", daemon) as other:
        ids = [f"p-{i}" if named else None for i in range(IN_FLIGHT)]
        handles = await asyncio.gather(*(client.submit([Rotate(90.0)], cid) for cid in ids))
        await other.submit([Rotate(45.0)], "someone-else")  # another client's events are not ours
        await asyncio.wait_for(asyncio.gather(*(accepted(h) for h in handles)), WAIT_S)
        assert all(h.events[0].kind == "accepted" for h in handles)
        assert len({h.command_id for h in handles}) == IN_FLIGHT
        await client.cancel(all=True)
        ends = await asyncio.wait_for(asyncio.gather(*(h.finished() for h in handles)), WAIT_S)
    assert all(len(e) == 1 for e in ends)


@pytest.mark.asyncio
async def test_beyond_the_bound_a_lost_event_raises(endpoint: str, monkeypatch: pytest.MonkeyPatch) -> None:
    """A stand-in drive-model on a real bus floods events of unknown paths while a submit without an
    id waits for its reply: the client drops the oldest beyond the bound, and that handle raises."""
    monkeypatch.setattr(client_module, "UNCLAIMED_EVENTS", 5)
    keys = Keys("didi")
    async with Bus(BusOptions.for_daemon(listen=(endpoint,))) as fake:
        release = asyncio.Event()

        async def submit(request: SubmitPath) -> Accepted:
            for i in range(10):
                fake.publish(keys.event("accepted"), MotionEvent("accepted", f"other-{i}", 0, Pose(), Pose()))
            fake.publish(keys.event("accepted"), MotionEvent("accepted", "cmd-1", 0, Pose(), Pose()))
            await release.wait()
            return Accepted("cmd-1", 0, 1)

        fake.serve_keyed(
            keys.key("drive/submit/*"),
            SubmitPath,
            lambda _, r: submit(r),
            lambda e: Rejected(e.field, e.rule),
        )
        async with LejonClient("didi", BusOptions.for_client(connect=(endpoint,)), timeout=WAIT_S) as client:
            pending = asyncio.create_task(client.submit([Rotate(90.0)]))
            for _ in range(1000):  # until the client has had to drop some (bounded; ~10 ms a turn)
                if client._lossy:
                    break
                await asyncio.sleep(0.01)
            release.set()
            handle = await pending
            assert [e.command_id for e in handle.events] == ["cmd-1"]  # the newest are kept
            with pytest.raises(EventsLost, match="cmd-1: over 5 events of unknown paths"):
                await handle.finished(WAIT_S)
