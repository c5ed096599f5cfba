"""The web server over a real bus (lockstep daemon), spoken to over HTTP and its WebSocket."""

from __future__ import annotations

import asyncio
import json
import shutil
from pathlib import Path
from typing import Any

import aiohttp
import pytest

from lejon_bus.bridge import Bus
from lejon_bus.client import LejonClient, Refused
from lejon_bus.session import BusOptions
from schemas.figures import Translate
from services.daemon import running_services
from services.web.server import PAGE_ESTOP_TIMEOUT_S, WebServer

DEPLOY = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"
WAIT_S = 15.0
SUBMIT = {"figures": [{"type": "translate", "distance_cm": 20.0}], "command_id": "web-t20"}


async def until(ws: aiohttp.ClientWebSocketResponse, found: Any, timeout: float = WAIT_S) -> dict[str, Any]:
    """The first robot update of the stream for which `found(update)` is true."""
    async with asyncio.timeout(timeout):
        async for message in ws:
            data = json.loads(message.data)
            for update in data["robots"].values():
                if found(update):
                    return dict(update)
    raise AssertionError("the stream ended")


def kinds(update: dict[str, Any]) -> list[str]:
    return [e["kind"] for e in update.get("events", [])]


@pytest.mark.asyncio
async def test_that_the_stream_shows_the_robot_and_a_submitted_figure_finishes(web: str) -> None:
    async with aiohttp.ClientSession() as http, http.ws_connect(f"{web}/ws") as ws:
        first = await until(ws, lambda u: u.get("presence", {}).get("drive-model"))
        assert first["presence"] == {"drive-model": True, "steerer": True, "rcx-sim": True}
        async with http.post(f"{web}/api/robots/didi/submit", json=SUBMIT) as response:
            assert response.status == 200
            assert await response.json() == {
                "type": "accepted",
                "command_id": "web-t20",
                "queue_position": 0,
                "figure_count": 1,
            }
        finished = await until(ws, lambda u: "finished" in kinds(u))
        end = finished["events"][-1]
        assert end["command_id"] == "web-t20"
        assert 19.0 < end["global_pose"][0] < 25.0, "DIDI coasts a little past its target"
        assert finished["track"] or finished.get("pose"), "the stream carries where the robot went"


@pytest.mark.asyncio
async def test_that_refusals_name_their_field_and_rule(web: str) -> None:
    base = f"{web}/api/robots"
    async with aiohttp.ClientSession() as http:
        bad = {"figures": [{"type": "translate", "distance_cm": 0}]}
        async with http.post(f"{base}/didi/submit", json=bad) as response:
            assert response.status == 400
            assert await response.json() == {
                "type": "rejected",
                "field": "figures[0].distance_cm",
                "rule": "must not be zero",
            }
        strong = {"figures": [{"type": "translate", "distance_cm": 10, "power": 9}]}
        async with http.post(f"{base}/didi/submit", json=strong) as response:  # refused by the daemon
            assert response.status == 200
            reply = await response.json()
            assert (reply["type"], reply["field"]) == ("rejected", "figures[0].power")
        async with http.post(f"{base}/didi/control", json={"type": "cancel"}) as response:
            assert (await response.json())["field"] == "command_id"
        async with http.post(f"{base}/no%2Fsuch/control", json={"type": "pause"}) as response:
            assert (await response.json())["field"] == "robot"
        async with http.post(f"{base}/ghost/control", json={"type": "pause"}) as response:
            assert response.status == 504, "nobody answers for a robot that is not there"


@pytest.mark.asyncio
async def test_that_other_sites_and_other_hosts_are_refused(web: str) -> None:
    async with aiohttp.ClientSession() as http:
        control = f"{web}/api/robots/didi/control"
        async with http.post(control, data='{"type": "pause"}') as response:  # a form's content type
            assert response.status == 415
        async with http.post(control, json={"type": "pause"}, headers={"Origin": "http://evil.test"}) as r:
            assert r.status == 403 and (await r.json())["field"] == "origin"
        async with http.get(f"{web}/", headers={"Host": "rebound.test"}) as response:
            assert response.status == 403 and (await response.json())["field"] == "host"
        async with http.get(f"{web}/") as response:
            page = await response.text()
            assert response.status == 200 and "/static/web.js" in page
        async with http.get(f"{web}/static/web.js") as response:
            assert response.status == 200 and "WebSocket" in await response.text()


@pytest.mark.asyncio
async def test_that_with_a_token_the_controls_need_it_and_the_page_holds_none(
    guarded_web: str, token: str
) -> None:
    control = f"{guarded_web}/api/robots/didi/control"
    async with aiohttp.ClientSession() as http:
        for headers, query in (({}, ""), ({"X-Lejon-Token": "wrong"}, ""), ({}, "?token=wrong")):
            async with http.post(control + query, json={"type": "pause"}, headers=headers) as response:
                assert response.status == 401 and (await response.json())["field"] == "token"
        async with http.post(control, json={"type": "clear"}, headers={"X-Lejon-Token": token}) as r:
            assert (await r.json())["type"] == "done"
        async with http.post(f"{control}?token={token}", json={"type": "reset-pose"}) as response:
            assert (await response.json())["type"] == "done"
        for path in ("/", "/static/web.js", "/static/web.css"):
            async with http.get(guarded_web + path) as response:
                assert token not in await response.text()
        for query, control in (("", False), (f"?token={token}", True)):  # guarding needs the token
            async with http.ws_connect(f"{guarded_web}/ws{query}") as ws:
                hello = json.loads((await ws.receive()).data)
                assert hello == {"type": "hello", "robots": {}, "control": control}


@pytest.mark.asyncio
@pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl binary")
async def test_that_behind_the_access_control_example_it_drives_with_the_operators_credentials(
    site: Any,
) -> None:
    """deploy/zenoh/router-acl.json5 on TLS (tests/conftest.py's throw-away CA): the daemon joins as
    `robot`, `lejon web --robots didi` as `operator` (who may ask and follow, never touch the
    motors): the page's figure still runs."""
    router = await Bus.open(site.router)
    try:
        robot = site.client("robot", "change-me-robot")
        async with running_services("didi", "didi", mode="lockstep", seed=7, bus=robot):
            server = WebServer(await Bus.open(site.client()), ["didi"], client="operator")
            host, port = await server.start("127.0.0.1", 0)
            web = f"http://{host}:{port}"
            try:
                async with aiohttp.ClientSession() as http, http.ws_connect(f"{web}/ws") as ws:
                    await until(ws, lambda u: len([s for s in u.get("presence", {}).values() if s]) == 3)
                    for _ in range(10):  # the queryable's declaration reaches the router asynchronously
                        async with http.post(f"{web}/api/robots/didi/submit", json=SUBMIT) as response:
                            if response.status == 200:
                                assert (await response.json())["type"] == "accepted"
                                break
                    else:
                        raise AssertionError("the operator's submit never got through")
                    finished = await until(ws, lambda u: "finished" in kinds(u))
                    assert finished["events"][-1]["command_id"] == "web-t20"
            finally:
                await server.close()
                await server.bus.close()
    finally:
        await router.close()


@pytest.mark.asyncio
async def test_that_a_page_of_listed_robots_controls_no_other(daemon: BusOptions) -> None:
    """`lejon web --robots r2,r3` beside DIDI: its submits and controls to didi are refused by
    name, and nothing reaches didi."""
    server = WebServer(await Bus.open(daemon), ["r2", "r3"])
    host, port = await server.start("127.0.0.1", 0)
    try:
        async with aiohttp.ClientSession() as http:
            for route, body in (("submit", SUBMIT), ("control", {"type": "cancel", "all": True})):
                async with http.post(f"http://{host}:{port}/api/robots/didi/{route}", json=body) as r:
                    assert r.status == 403
                    assert await r.json() == {
                        "type": "rejected",
                        "field": "robot",
                        "rule": "didi is not one of this page's robots (r2, r3)",
                    }
        async with LejonClient("didi", daemon) as client:
            state = await client.state()
            assert state.state == "IDLE" and state.current is None and state.queued_paths == 0
    finally:
        await server.close()
        await server.bus.close()


@pytest.mark.asyncio
async def test_that_a_robot_nobody_serves_is_said_so_not_a_timeout(daemon: BusOptions) -> None:
    """No drive-model of `ghost` on the bus: zenoh knows at once, and the refusal says so rather
    than `no answer within 2 s` after a few ms."""
    server = WebServer(await Bus.open(daemon), ["didi", "ghost"], timeout=2.0)
    host, port = await server.start("127.0.0.1", 0)
    try:
        async with (
            aiohttp.ClientSession() as http,
            http.post(f"http://{host}:{port}/api/robots/ghost/control", json={"type": "pause"}) as r,
        ):
            assert r.status == 504
            assert (await r.json())["rule"] == (
                "no drive-model of ghost is on the bus (is `lejon run --robot ghost` running?)"
            )
    finally:
        await server.close()
        await server.bus.close()


def check_in(station: str, *, pressed: bool = False, guard: bool = False) -> dict[str, Any]:
    return {"type": "estop", "station": station, "pressed": pressed, "guard": guard}


@pytest.mark.asyncio
async def test_a_guarding_page_whose_socket_drops_stops_the_robot_and_an_unguarded_one_does_not(
    realtime: BusOptions, realtime_web: str
) -> None:
    """Guarding, the server relays the page's check-ins; when its socket drops the endpoint falls
    silent and the robot stops; unguarding leaves cleanly; another page's release releases it."""
    url = f"{realtime_web}/ws"
    async with LejonClient("didi", realtime, client="alice") as alice, aiohttp.ClientSession() as http:
        events = alice.estop_events()
        await alice.submit([Translate(20000.0)], "far")
        async with http.ws_connect(url) as ws:
            assert json.loads((await ws.receive()).data) == {"type": "hello", "robots": {}, "control": True}
            await ws.send_json(check_in("page-quiet", guard=True))
            await ws.send_json(check_in("page-quiet"))  # unguard: a release, not a silence
        with pytest.raises(TimeoutError):  # nothing to await: no stop within the timeout and more
            await events.get(PAGE_ESTOP_TIMEOUT_S + 1.0)
        async with http.ws_connect(url) as ws:
            await ws.send_json(check_in("page-guard", guard=True))
        stopped = await events.get(PAGE_ESTOP_TIMEOUT_S + WAIT_S)
        assert stopped.kind == "stopped" and stopped.stopped_by[0].endswith("/page-guard")
        with pytest.raises(Refused):
            await alice.resume()
        async with http.ws_connect(url) as ws:  # another page presses and releases
            await ws.send_json(check_in("page-other", pressed=True))
            await ws.send_json(check_in("page-other"))
            async with asyncio.timeout(WAIT_S):  # the drive-model's view, which a resume asks
                while (await alice.state()).estop:
                    await asyncio.sleep(0.05)
        assert (await alice.resume()).state == "MOVING"
        await alice.cancel("far")
