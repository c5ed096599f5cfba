"""`lejon foxglove`'s server: a client speaking the Foxglove WebSocket protocol is advertised every
channel of a robot, subscribes, and receives the bus messages and the Foxglove poses of a simulated
run as message data. The foxglove-sdk's server names the protocol `foxglove.sdk.v1` (the same
messages as `foxglove.websocket.v1`, renamed); a client offers both, as the Foxglove app does."""

from __future__ import annotations

import asyncio
import base64
import json
import signal
import struct
import sys
from pathlib import Path
from typing import Any

import aiohttp
import pytest
from recorded import Run, daemon, drive

from lejon_bus.bridge import Bus
from lejon_bus.net import free_endpoint, free_port
from lejon_bus.session import BusOptions
from schemas.figures import Translate
from services.recording.channels import schema_of
from services.recording.live import Live
from services.recording.scene import SCHEMAS

SUBPROTOCOLS = ("foxglove.sdk.v1", "foxglove.websocket.v1")
MESSAGE_DATA = 0x01
ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.asyncio
async def test_that_a_protocol_client_is_advertised_the_channels_and_gets_the_messages() -> None:
    async with (
        daemon(["didi"]) as endpoint,
        Bus(BusOptions.for_client(connect=(endpoint,))) as bus,
        Live(bus, ["didi"], port=free_port()) as live,
        aiohttp.ClientSession() as http,
        http.ws_connect(f"ws://127.0.0.1:{live.port}", protocols=SUBPROTOCOLS) as ws,
    ):
        assert ws.protocol == "foxglove.sdk.v1"
        forwarding = asyncio.ensure_future(live.run())
        channels: dict[int, dict[str, Any]] = {}
        async with asyncio.timeout(10.0):
            info = json.loads((await ws.receive()).data)
            assert info["op"] == "serverInfo" and info["name"] == "lejon"
            while not {"lejon/didi/drive/event/finished", "/didi/pose/true"} <= {
                c["topic"] for c in channels.values()
            }:
                message = json.loads((await ws.receive()).data)
                if message["op"] == "advertise":
                    channels.update({c["id"]: c for c in message["channels"]})
        by_topic = {c["topic"]: c for c in channels.values()}
        finished = by_topic["lejon/didi/drive/event/finished"]
        assert (finished["encoding"], finished["schemaName"], finished["schemaEncoding"]) == (
            "json",
            "motion-event",
            "jsonschema",
        )
        assert finished["schema"].encode() == schema_of("motion-event")
        true = by_topic["/didi/pose/true"]
        assert (true["encoding"], true["schemaName"]) == ("protobuf", "foxglove.PoseInFrame")
        assert base64.b64decode(true["schema"]) == SCHEMAS["foxglove.PoseInFrame"].data
        subscriptions = {i: c["topic"] for i, c in enumerate(channels.values(), 1)}
        topic_id = {c["topic"]: c["id"] for c in channels.values()}
        await ws.send_json(
            {
                "op": "subscribe",
                "subscriptions": [{"id": i, "channelId": topic_id[t]} for i, t in subscriptions.items()],
            }
        )
        await live.until_subscribed(list(subscriptions.values()), 10.0)  # the server's listener says so
        run = Run()
        await drive(endpoint, ["didi"], [Translate(30.0)], run)
        got: dict[str, list[bytes]] = {}
        async with asyncio.timeout(10.0):
            while "lejon/didi/drive/event/finished" not in got or "/didi/pose/true" not in got:
                message = await ws.receive()
                if message.type == aiohttp.WSMsgType.BINARY and message.data[0] == MESSAGE_DATA:
                    subscription, _stamp = struct.unpack_from("<IQ", message.data, 1)
                    got.setdefault(subscriptions[subscription], []).append(message.data[13:])
        forwarding.cancel()
        await asyncio.gather(forwarding, return_exceptions=True)
    ends = [p for k, p in run.seen if k == "lejon/didi/drive/event/finished"]
    assert got["lejon/didi/drive/event/finished"] == ends
    assert json.loads(ends[0])["kind"] == "finished"
    assert got["/didi/pose/true"][0]  # a PoseInFrame's bytes (decoded in test_scene)
    assert live.forwarded >= len(got)


@pytest.mark.asyncio
async def test_that_lejon_foxglove_serves_until_interrupted() -> None:
    endpoint, port = free_endpoint(), free_port()
    async with Bus(BusOptions.for_daemon(listen=(endpoint,))):
        args = ["foxglove", "--robots", "a,b", "--port", str(port), "--connect", endpoint]
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-m", "services.cli.main", *args, cwd=ROOT, stderr=asyncio.subprocess.PIPE
        )
        try:
            assert proc.stderr is not None
            line = await asyncio.wait_for(proc.stderr.readline(), 30.0)
            assert f"a, b on ws://127.0.0.1:{port}" in line.decode()
            async with (
                aiohttp.ClientSession() as http,
                http.ws_connect(f"ws://127.0.0.1:{port}", protocols=SUBPROTOCOLS) as ws,
            ):
                topics: set[str] = set()
                async with asyncio.timeout(10.0):
                    while "/b/tracks" not in topics:
                        message = json.loads((await ws.receive()).data)
                        topics |= {c["topic"] for c in message.get("channels", [])}
                assert {"lejon/a/rcx/sensors", "lejon/b/drive/event/finished", "/tf"} <= topics
            proc.send_signal(signal.SIGINT)
            _, err = await asyncio.wait_for(proc.communicate(), 20.0)
            assert proc.returncode == 0, err.decode()
            assert "messages forwarded" in err.decode()
        finally:
            if proc.returncode is None:
                proc.kill()
                await proc.wait()
