"""`lejon foxglove`: the bus served live over the Foxglove WebSocket protocol (foxglove-sdk's
server, subprotocol `foxglove.websocket.v1`), so Foxglove shows a fleet as it drives.

The channels are the recording's: each key of `lejon/<robot>/**` with its JSON Schema and JSON
messages, and the poses, frames and tracks of scene.py in the foxglove schemas. Every channel a
robot can publish on is advertised when the server starts (a key that appears later is advertised
then), so a client subscribes before the first message. The bus is read with the LATEST policy:
a slow viewer loses old messages, it never slows a robot down.

Usage::

    async with Live(bus, ["didi"], port=8765) as live:   # listening: ws://127.0.0.1:8765
        await live.run()                                  # until cancelled
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Sequence
from types import TracebackType
from typing import get_args

import foxglove
from foxglove import Channel, Context, Schema
from foxglove.websocket import ChannelView, Client, ServerListener, WebSocketServer

from lejon_bus.bridge import Bus, Raw, Subscription
from lejon_bus.keys import KEY_SPECS, Delivery, Keys
from schemas.drive import EventKind
from services.recording import scene
from services.recording.channels import MESSAGE_ENCODING, SCHEMA_ENCODING, schema_of, stem_of

QUEUE = 4096
DERIVED_TOPICS = ("pose/odometry", "pose/true", "pose/target", "tracks")


def known_keys(robot: str) -> list[str]:
    """Every key a robot publishes on (the key table's publications, each event kind)."""
    keys = Keys(robot)
    out = []
    for spec in KEY_SPECS:
        if spec.role != "publish":
            continue
        if spec.suffix == "drive/event/*":
            out += [keys.event(kind) for kind in get_args(EventKind)]
        else:
            out.append(keys.key(spec.suffix))
    return out


class _Listener(ServerListener):
    """The server's callbacks (on its own thread), handed to the loop: who subscribed to what."""

    def __init__(self, loop: asyncio.AbstractEventLoop, live: Live) -> None:
        self._loop, self._live = loop, live

    def on_subscribe(self, client: Client, channel: ChannelView) -> None:
        self._loop.call_soon_threadsafe(self._live._subscribed, channel.topic, True)

    def on_unsubscribe(self, client: Client, channel: ChannelView) -> None:
        self._loop.call_soon_threadsafe(self._live._subscribed, channel.topic, False)


class Live:
    def __init__(
        self,
        bus: Bus,
        robots: Sequence[str],
        host: str = "127.0.0.1",
        port: int = 8765,
        context: Context | None = None,
    ) -> None:
        self._bus = bus
        self.robots = list(robots)
        self._host, self._port = host, port
        self.context = context or Context()
        self._channels: dict[str, Channel] = {}
        self._scene = scene.Scene()
        self._subscriptions: list[Subscription[Raw]] = []
        self.server: WebSocketServer | None = None
        self.forwarded = 0
        self.subscribed: dict[str, int] = {}
        """Topic → the clients subscribed to it now."""
        self._changed = asyncio.Event()

    @property
    def port(self) -> int:
        assert self.server is not None
        return self.server.port

    async def __aenter__(self) -> Live:
        for robot in self.robots:
            for key in known_keys(robot):
                self._bus_channel(key)
            for topic in DERIVED_TOPICS:
                schema = "foxglove.SceneUpdate" if topic == "tracks" else "foxglove.PoseInFrame"
                self._derived_channel(f"/{robot}/{topic}", schema)
        self._derived_channel("/tf", "foxglove.FrameTransform")
        self.server = foxglove.start_server(
            name="lejon",
            host=self._host,
            port=self._port,
            context=self.context,
            server_listener=_Listener(asyncio.get_running_loop(), self),
        )
        for robot in self.robots:
            self._subscriptions.append(self._bus.subscribe_raw(Keys(robot).all, Delivery.LATEST, QUEUE))
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, error: BaseException | None, tb: TracebackType | None
    ) -> None:
        for subscription in self._subscriptions:
            await subscription.close()
        if self.server is not None:
            self.server.stop()
        for channel in self._channels.values():
            channel.close()

    def _subscribed(self, topic: str, on: bool) -> None:
        self.subscribed[topic] = max(0, self.subscribed.get(topic, 0) + (1 if on else -1))
        self._changed.set()

    async def until_subscribed(self, topics: Sequence[str], timeout: float) -> None:
        """Until a client subscribed to each of `topics` (TimeoutError after `timeout` s)."""
        async with asyncio.timeout(timeout):
            while not all(self.subscribed.get(t, 0) > 0 for t in topics):
                self._changed.clear()
                await self._changed.wait()

    def _bus_channel(self, key: str) -> Channel:
        channel = self._channels.get(key)
        if channel is None:
            stem = stem_of(key)
            schema = Schema(name=stem, encoding=SCHEMA_ENCODING, data=schema_of(stem)) if stem else None
            channel = Channel(key, schema=schema, message_encoding=MESSAGE_ENCODING, context=self.context)
            self._channels[key] = channel
        return channel

    def _derived_channel(self, topic: str, schema: str) -> Channel:
        channel = self._channels.get(topic)
        if channel is None:
            channel = Channel(
                topic,
                schema=scene.SCHEMAS[schema],
                message_encoding=scene.MESSAGE_ENCODING,
                context=self.context,
            )
            self._channels[topic] = channel
        return channel

    def forward(self, raw: Raw, log_time_ns: int) -> None:
        """One bus message to its channel, and what Foxglove shows of it to theirs."""
        self._bus_channel(raw.key).log(raw.payload, log_time=log_time_ns)
        for derived in self._scene.feed(raw.key, raw.payload, log_time_ns):
            self._derived_channel(derived.topic, derived.schema).log(derived.data, log_time=log_time_ns)
        self.forwarded += 1

    async def _pump(self, subscription: Subscription[Raw]) -> None:
        async for raw in subscription:
            self.forward(raw, time.time_ns())

    async def run(self) -> None:
        """Forward until cancelled."""
        await asyncio.gather(*(self._pump(s) for s in self._subscriptions))
