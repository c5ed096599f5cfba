"""Many clients, one robot, on a loopback daemon: every path records who submitted it, clients act
on their own paths by default, a supervisor and the lease holder on anybody's, an observer only
looks; the lease keeps others from driving and, when it lapses, ends its holder's paths."""

from __future__ import annotations

import asyncio
from collections.abc import AsyncIterator
from pathlib import Path

import pytest
import pytest_asyncio

from lejon_bus.bridge import Bus
from lejon_bus.client import Leased, LejonClient, Refused
from lejon_bus.keys import Keys
from lejon_bus.session import BusOptions
from schemas.clients import LeaseEvent
from schemas.drive import Cancel, ControlReply, Rejected, SubmitPath, SubmitReply
from schemas.figures import Translate
from services.cli.main import main
from services.daemon import running_services

WAIT_S = 20.0
K = Keys("didi")
FAR = Translate(20000.0)
"""A figure that runs until it is cancelled (200 m)."""


@pytest_asyncio.fixture
async def daemon(endpoint: str) -> AsyncIterator[BusOptions]:
    roles = {"teacher": "supervisor", "guest": "observer"}
    options = BusOptions.for_daemon(listen=(endpoint,))
    async with running_services("didi", "didi", mode="lockstep", seed=7, bus=options, roles=roles):  # type: ignore[arg-type]
        yield BusOptions.for_client(connect=(endpoint,))


async def started(client: LejonClient, command_id: str) -> None:
    events = client.events()
    try:
        async with asyncio.timeout(WAIT_S):
            while True:
                status = await client.status(command_id)
                if status.status == "running":
                    return
                await events.get(WAIT_S)
    finally:
        await events.close()


@pytest.mark.asyncio
async def test_each_path_names_its_submitter_and_others_cannot_touch_it(daemon: BusOptions) -> None:
    async with (
        LejonClient("didi", daemon, client="alice") as alice,
        LejonClient("didi", daemon, client="bob") as bob,
        LejonClient("didi", daemon, client="teacher") as teacher,
        LejonClient("didi", daemon, client="guest") as guest,
    ):
        far = await alice.submit([FAR], "a-far")
        mine = await bob.submit([Translate(10.0)], "b-1")
        await started(alice, "a-far")
        state = await guest.state()
        assert state.current is not None and state.current.client == "alice"
        assert [(p.command_id, p.client) for p in state.queue] == [("b-1", "bob")]
        assert (await bob.status("a-far")).client == "alice"
        assert {e.client for e in far.events} == {"alice"}  # accepted, started: named

        with pytest.raises(Refused) as refused:
            await bob.cancel("a-far")
        assert refused.value.field == "command_id"
        assert refused.value.rule.startswith("a-far is alice's path: cancelling it needs the lease")
        with pytest.raises(Refused, match="the running path a-far is alice's: pausing it needs"):
            await bob.pause()
        done = await bob.cancel(all=True)  # only bob's own: the running one is alice's
        assert done.affected == ["b-1"] and done.state == "MOVING"
        (end,) = await mine.finished(WAIT_S)
        assert end.kind == "cancelled" and end.client == "bob"
        assert (await alice.status("a-far")).status == "running"

        with pytest.raises(Refused, match="guest is an observer: it may look, not drive"):
            await guest.submit([Translate(10.0)])
        with pytest.raises(Refused, match="guest is an observer"):
            await guest.cancel("a-far")

        assert (await teacher.pause()).state == "PAUSED"  # a supervisor acts on anybody's path
        assert (await teacher.cancel("a-far")).affected == ["a-far"]
        (end,) = await far.finished(WAIT_S)
        assert end.kind == "cancelled" and end.client == "alice"


@pytest.mark.asyncio
async def test_a_request_on_its_own_key_cannot_speak_as_another(daemon: BusOptions) -> None:
    """On `drive/submit/<client>` the key's chunk is the client: a body naming another is refused,
    and nothing is queued. The bare key takes the body's name (a loopback daemon trusts it)."""
    async with await Bus.open(daemon) as bus, LejonClient("didi", daemon, client="alice") as alice:
        forged = SubmitPath([Translate(10.0)], "forged", client="alice")
        reply = await bus.query(K.submit_as("mallory"), forged, SubmitReply, timeout=5.0)
        assert reply == Rejected("client", "a request on 'mallory''s key may not speak as 'alice'")
        assert (await alice.status("forged")).status == "unknown"
        cancel = Cancel(all=True, client="alice")
        reply = await bus.query(K.control_as("mallory"), cancel, ControlReply, timeout=5.0)
        assert isinstance(reply, Rejected) and reply.field == "client"
        bare = SubmitPath([Translate(10.0)], "bare", client="carol")
        accepted = await bus.query(K.submit, bare, SubmitReply, timeout=5.0)
        assert not isinstance(accepted, Rejected)
        assert (await alice.status("bare")).client == "carol"


@pytest.mark.asyncio
async def test_the_lease_refuses_others_says_who_and_a_supervisor_takes_it(daemon: BusOptions) -> None:
    async with (
        LejonClient("didi", daemon, client="alice") as alice,
        LejonClient("didi", daemon, client="bob") as bob,
        LejonClient("didi", daemon, client="teacher") as teacher,
    ):
        told = alice.lease_events()
        async with alice.lease(ttl_s=5.0) as lease:
            assert lease.holder == "alice" and 4.0 < lease.expires_in_s <= 5.0
            with pytest.raises(Leased) as refused:
                await bob.submit([Translate(10.0)])
            assert refused.value.field == "lease"
            assert refused.value.rule.startswith(f"robot leased by alice until {lease.until} (")
            with pytest.raises(Leased):
                await bob.acquire_lease()
            with pytest.raises(Refused, match="only a supervisor may take the lease; bob's role is operator"):
                await bob.take_lease()
            shown, asked = (await bob.state()).lease, await bob.lease_status()
            assert shown is not None and asked is not None
            assert (shown.holder, shown.until) == (asked.holder, asked.until) == ("alice", lease.until)
            handle = await alice.submit([Translate(10.0)])
            assert (await handle.finished(WAIT_S))[0].kind == "finished"

            taken = await teacher.take_lease(ttl_s=5.0)
            assert taken.holder == "teacher"
            event = await told.get(WAIT_S)
            while event.kind != "taken":
                event = await told.get(WAIT_S)
            assert event == LeaseEvent(
                "taken", "alice", "teacher", "taken by teacher (supervisor)", event.lease
            )
            with pytest.raises(Leased, match="robot leased by teacher"):
                await alice.submit([Translate(10.0)])
        await teacher.return_lease()
        assert await bob.lease_status() is None
        handle = await bob.submit([Translate(10.0)])  # no lease: anyone may queue again
        assert (await handle.finished(WAIT_S))[0].kind == "finished"


@pytest.mark.asyncio
async def test_a_lapsed_lease_stops_its_holders_paths(realtime: BusOptions) -> None:
    async with LejonClient("didi", realtime, client="alice") as alice:
        events = alice.lease_events()
        await alice.acquire_lease(ttl_s=0.5, on_lapse="stop")  # and no keep-alive
        far = await alice.submit([FAR, Translate(10.0)], "a-far")
        queued = await alice.submit([Translate(10.0)], "a-next")
        assert (await events.get(WAIT_S)).kind == "acquired"
        lapsed = await events.get(WAIT_S)
        assert lapsed.kind == "lapsed" and lapsed.holder == "alice"
        assert "its 1 queued paths are cancelled and its running figure stops now" in lapsed.reason
        assert [e.kind for e in await far.finished(WAIT_S)] == ["cancelled", "cancelled"]
        assert [e.kind for e in await queued.finished(WAIT_S)] == ["cancelled"]
        assert await alice.lease_status() is None


@pytest.mark.asyncio
async def test_a_lapsed_lease_with_finish_ends_the_running_figure_and_drops_the_rest(
    realtime: BusOptions,
) -> None:
    async with LejonClient("didi", realtime, client="alice") as alice:
        events = alice.lease_events()
        path = await alice.submit([Translate(30.0), Translate(10.0)], "a-two")  # seconds of driving
        await started(alice, "a-two")
        await alice.pause()  # the first figure waits until the lease has lapsed
        state = await alice.state()
        assert state.current is not None and state.current.figure_index == 0
        await alice.acquire_lease(ttl_s=0.3, on_lapse="finish")
        assert [(await events.get(WAIT_S)).kind for _ in range(2)] == ["acquired", "lapsed"]
        await alice.resume()
        first, rest = await path.finished(WAIT_S)
        assert first.kind == "finished"
        assert rest.kind == "cancelled" and rest.reason.startswith("lease lapsed: the figure finished")


@pytest.mark.asyncio
async def test_the_cli_acts_as_named_and_exits_6_while_another_holds_the_lease(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str], monkeypatch: pytest.MonkeyPatch, tmp_path: Path
) -> None:
    connect = ["--connect", daemon.connect[0]]
    async with LejonClient("didi", daemon, client="alice") as alice:
        await alice.acquire_lease(ttl_s=30.0)
        code = await asyncio.to_thread(main, ["send", "translate", "10", "--as", "bob", *connect])
        assert code == 6
        assert "lejon: refused lease: robot leased by alice until " in capsys.readouterr().err
        monkeypatch.setenv("LEJON_CLIENT", "alice")
        code = await asyncio.to_thread(
            main, ["send", "translate", "10", "--id", "by-env", "--wait", *connect]
        )
        assert code == 0
        assert capsys.readouterr().out.splitlines()[-1].startswith("finished  by-env #0")
        assert (await alice.status("by-env")).client == "alice"
        code = await asyncio.to_thread(main, ["state", "--as", "bob", *connect])
        assert code == 0
        assert "lease    held by alice until " in capsys.readouterr().out
        assert await asyncio.to_thread(main, ["state", "--as", "@bad", *connect]) == 2
        assert "invalid client: must be 1-64 characters" in capsys.readouterr().err


@pytest.mark.asyncio
async def test_lejon_lease_acquires_shows_and_returns(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    connect = ["--connect", daemon.connect[0]]

    async def lejon(*argv: str) -> int:
        return await asyncio.to_thread(main, [*argv, *connect])

    assert await lejon("lease", "acquire", "--as", "alice", "--ttl", "30", "--on-lapse", "finish") == 0
    assert capsys.readouterr().out.startswith("lease    held by alice until ")
    assert await lejon("lease", "acquire", "--as", "bob") == 6
    assert "refused lease: robot leased by alice" in capsys.readouterr().err
    assert await lejon("lease", "take", "--as", "bob") == 2
    assert "only a supervisor may take the lease; bob's role is operator" in capsys.readouterr().err
    assert await lejon("lease", "status", "--as", "bob") == 0
    assert "on lapse: finish" in capsys.readouterr().out
    assert await lejon("lease", "return", "--as", "bob") == 6
    assert "bob does not hold the lease (alice does)" in capsys.readouterr().err
    assert await lejon("lease", "return", "--as", "alice") == 0
    assert await lejon("lease", "status") == 0
    assert capsys.readouterr().out.splitlines()[-1] == "lease    nobody holds it (anyone may queue)"
