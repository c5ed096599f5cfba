"""The web server of `lejon web`: one page, one WebSocket, two control routes; a zenoh client.

It talks to the robots only through the documented keys (lejon_bus.keys): it follows
`drive/report`, `drive/event/*`, `rcx/truth` and the liveliness tokens `alive/*`, asks
`drive/state` after each event, and sends `drive/submit` and `drive/control` for the page. The
page gets, at most once per tick (TICK_HZ), one update per robot that changed (services.web.view),
so a fleet of 100 robots at 10 reports/s is 30 small messages/s, not 1000.

Security rules kept here:
- The page holds no secret; the bus credentials stay in the server's zenoh config.
- With a token, the control routes answer 401 unless the request carries it (`?token=` or the
  `X-Lejon-Token` header); the view itself is read-only.
- Controls take only `application/json` (a cross-site form cannot send that without a CORS
  preflight, which this server never grants), and a request whose Origin is not this host is
  refused: no other site can drive a robot through the operator's browser.
- Listening on loopback, only loopback Host names are served (no DNS rebinding).
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import ipaddress
import logging
import re
import time
from collections.abc import Awaitable, Callable
from importlib import resources
from typing import Any
from urllib.parse import urlsplit

import msgspec
from aiohttp import WSMsgType, web

from lejon_bus.bridge import Bus, BusError, ErrorReply, NoReply, PresenceChange, Raw, Subscription
from lejon_bus.client import default_identity
from lejon_bus.codec import decode
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import PREFIX, Delivery, Keys, check_client, check_robot
from schemas.drive import (
    Accepted,
    ControlReply,
    ControlRequest,
    DriveState,
    MotionEvent,
    MotionReport,
    PathStatus,
    StatusReply,
    StatusRequest,
    SubmitPath,
    SubmitReply,
)
from schemas.estop import EStopCheckIn
from schemas.rcx import TruthPose
from services.web.view import FleetView, gone

log = logging.getLogger("lejon.web")

TICK_HZ = 30.0
CLIENT_BACKLOG = 64
"""Messages queued for one page; a page this far behind is dropped (it reconnects for a snapshot)."""
TELEMETRY_CAPACITY = 8192
TOKEN_HEADER = "X-Lejon-Token"
STATIC = resources.files("services.web") / "static"
_LOOPBACK_NAMES = {"localhost", "127.0.0.1", "::1"}


PAGE_ESTOP_TIMEOUT_S = 3.0
"""A pressed or guarding page checks in twice a second; a background tab's timers may run once a
second."""
PAGE_STATION = re.compile(r"page-[A-Za-z0-9]{1,16}")
"""The station a page names itself by (kept by its tab across reconnects): `<client>/page-...`."""


def is_loopback(host: str) -> bool:
    if host in _LOOPBACK_NAMES:
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def now_ms() -> float:
    return time.time() * 1000.0


class _Page:
    """One connected page: a bounded queue of encoded messages and the task that sends them."""

    def __init__(self, ws: web.WebSocketResponse) -> None:
        self.ws = ws
        self.queue: asyncio.Queue[str] = asyncio.Queue(CLIENT_BACKLOG)
        self.task: asyncio.Task[None] | None = None
        self.station = ""
        """Its e-stop endpoint's station, once it has checked in."""
        self.pressed = False
        self.holding = False
        """Its endpoint is registered (pressed or guarding): dropping the page leaves it silent."""

    def offer(self, text: str) -> bool:
        try:
            self.queue.put_nowait(text)
        except asyncio.QueueFull:
            return False
        return True

    async def pump(self) -> None:
        with contextlib.suppress(ConnectionError, RuntimeError):  # the page went away
            while True:
                await self.ws.send_str(await self.queue.get())


class WebServer:
    """The view of `robots` (None: every robot whose services show up) over an open bus."""

    def __init__(
        self,
        bus: Bus,
        robots: list[str] | None = None,
        *,
        token: str | None = None,
        timeout: float = 2.0,
        loopback_only: bool = True,
        client: str = "",
    ) -> None:
        """`client`: who the page's requests come from (their keys `drive/submit/<client>`; behind
        the secure router the server's zenoh user); "" the default identity."""
        self.bus = bus
        self.client = check_client(client or default_identity())
        self.robots = list(robots) if robots is not None else None
        """The robots that may be controlled from the page (None: any robot)."""
        self.view = FleetView(robots)
        self.token = token
        self.timeout = timeout
        self.loopback_only = loopback_only
        self._pages: list[_Page] = []
        self._joining: list[_Page] = []
        self._state_queries: set[str] = set()
        self._subscriptions: list[Subscription[Any]] = []
        self._runner: web.AppRunner | None = None
        self._gone: set[str] = set()
        """Stations of pages that went away holding their endpoint (silent now): a release from
        another page releases them too."""

    # -- lifecycle --------------------------------------------------------------------------------

    async def start(self, host: str = "127.0.0.1", port: int = 8080) -> tuple[str, int]:
        """Follow the bus, then serve HTTP; returns the address bound (port 0: a free one)."""
        chunks = sorted(self.view.robots) if self.view.fixed else ["*"]
        for chunk in chunks:
            root = f"{PREFIX}/{chunk}"
            self._follow(f"{root}/drive/report", Delivery.LATEST, self._on_report)
            self._follow(f"{root}/rcx/truth", Delivery.LATEST, self._on_truth)
            self._follow(f"{root}/drive/event/*", Delivery.RELIABLE, self._on_event)
            self._follow(f"{root}/estop/event/*", Delivery.RELIABLE, self._on_estop)
            self._follow(f"{root}/lease/event", Delivery.RELIABLE, self._on_lease)
            alive = self.bus.watch_alive(f"{root}/alive/*")
            self._subscriptions.append(alive)
            self.bus.handle(alive, self._on_presence, f"web presence {chunk}")
        self.bus.spawn(self._tick(), "web tick")
        self._runner = web.AppRunner(self.app(), access_log=None, shutdown_timeout=1.0)
        await self._runner.setup()
        await web.TCPSite(self._runner, host, port).start()
        address = self._runner.addresses[0]
        return str(address[0]), int(address[1])

    async def close(self) -> None:
        for page in self._pages + self._joining:
            with contextlib.suppress(Exception):
                await page.ws.close()
        if self._runner is not None:
            await self._runner.cleanup()
        for sub in self._subscriptions:
            await sub.close()

    def app(self) -> web.Application:
        app = web.Application(middlewares=[self._guard], client_max_size=1 << 20)
        app.router.add_get("/", self._index)
        app.router.add_get("/ws", self._websocket)
        app.router.add_post("/api/robots/{robot}/submit", self._submit)
        app.router.add_post("/api/robots/{robot}/control", self._control)
        app.router.add_static("/static", str(STATIC))
        return app

    # -- the bus ----------------------------------------------------------------------------------

    def _follow(self, key: str, delivery: Delivery, handler: Callable[[str, Raw], None]) -> None:
        sub = self.bus.subscribe_raw(key, delivery, TELEMETRY_CAPACITY)
        self._subscriptions.append(sub)
        self.bus.handle(sub, lambda raw: handler(raw.key.split("/")[1], raw), f"web {key}")

    def _on_report(self, robot: str, raw: Raw) -> None:
        self.view.on_report(robot, decode(raw.payload, MotionReport), now_ms())

    def _on_truth(self, robot: str, raw: Raw) -> None:
        self.view.on_truth(robot, decode(raw.payload, TruthPose).pose)

    def _on_event(self, robot: str, raw: Raw) -> None:
        self.view.on_event(robot, decode(raw.payload, MotionEvent), now_ms())

    def _on_estop(self, robot: str, raw: Raw) -> None:
        """The steerer or the RCX stopped, released or resumed: the drive-model's state says the rest."""
        if robot in self.view.robots:
            self.view.state_wanted.add(robot)

    def _on_lease(self, robot: str, raw: Raw) -> None:
        if robot in self.view.robots:
            self.view.state_wanted.add(robot)

    def _on_presence(self, change: PresenceChange) -> None:
        parts = change.key.split("/")  # lejon/<robot>/alive/<service>
        if len(parts) == 4:
            robot, service = parts[1], parts[3]
            was_gone = self.view.robots.get(robot) is not None and "drive-model" in gone(
                self.view.robots[robot]
            )
            self.view.on_presence(robot, service, change.alive)
            if service == "drive-model" and change.alive and was_gone:
                self.bus.spawn(self._catch_up(robot), f"web catch up {robot}")

    async def _catch_up(self, robot: str) -> None:
        """A drive-model came back: ask `status` for the paths the page showed, and show the
        terminal events it missed (a restarted drive-model fails its unfinished figures before
        this server's subscription reaches it)."""
        view = self.view.robots.get(robot)
        if view is None:
            return
        shown = {(e["command_id"], e["figure_index"], e["kind"]) for e in view.events}
        ids = {e["command_id"] for e in view.events}
        if view.drive is not None:
            if view.drive["current"] is not None:
                ids.add(view.drive["current"]["command_id"])
            ids |= {p["command_id"] for p in view.drive["queue"]}
        for command_id in sorted(ids):
            try:
                status = await self.bus.query(
                    Keys(robot).status, StatusRequest(command_id), StatusReply, timeout=self.timeout
                )
            except (BusError, InvalidInput) as error:
                log.info("no status of %s on %s: %s", command_id, robot, error)
                continue
            if isinstance(status, PathStatus):
                for event in status.terminal:
                    if (event.command_id, event.figure_index, event.kind) not in shown:
                        self.view.on_event(robot, event, now_ms())

    async def _ask_state(self, robot: str) -> None:
        try:
            state = await self.bus.query(Keys(robot).state, None, DriveState, timeout=self.timeout)
        except (BusError, InvalidInput) as error:
            log.info("no state of %s: %s", robot, error)
        else:
            self.view.on_state(robot, state)
        finally:
            self._state_queries.discard(robot)

    async def _tick(self) -> None:
        """Once per frame: one update per changed robot to every page, snapshots to new pages."""
        period = 1.0 / TICK_HZ
        while True:
            await asyncio.sleep(period)
            try:
                self._frame()
            except Exception:  # one bad frame must not stop the view
                log.exception("web frame failed")

    def _frame(self) -> None:
        for robot in self.view.take_state_requests():
            if robot in self._state_queries:
                self.view.state_wanted.add(robot)  # ask again once the answer is in
                continue
            self._state_queries.add(robot)
            self.bus.spawn(self._ask_state(robot), f"web state {robot}")
        updates = self.view.take_updates()
        if updates and self._pages:
            self._broadcast(self._pages, "update", updates)
        if self._joining:
            joining, self._joining = self._joining, []
            self._pages += joining
            self._broadcast(joining, "snapshot", self.view.snapshot())

    def _broadcast(self, pages: list[_Page], kind: str, robots: dict[str, Any]) -> None:
        text = msgspec.json.encode({"type": kind, "t": now_ms(), "robots": robots}).decode()
        for page in list(pages):  # a slow page is dropped from `pages` on the way
            if not page.offer(text):
                log.warning("a page fell %d messages behind: closing it (it reconnects)", CLIENT_BACKLOG)
                self._drop(page)
                self.bus.spawn(_close(page.ws), "web close a slow page")

    def _drop(self, page: _Page) -> None:
        for pages in (self._pages, self._joining):
            if page in pages:
                pages.remove(page)
        if page.task is not None:
            page.task.cancel()

    # -- HTTP -------------------------------------------------------------------------------------

    @web.middleware
    async def _guard(
        self, request: web.Request, handler: Callable[[web.Request], Awaitable[web.StreamResponse]]
    ) -> web.StreamResponse:
        """Loopback Host names only when listening on loopback; same-origin requests only."""
        host = request.url.host or ""
        if self.loopback_only and not is_loopback(host):
            return _refused(403, "host", "this server listens on loopback: use 127.0.0.1 or localhost")
        origin = request.headers.get("Origin")
        if origin is not None and urlsplit(origin).netloc != request.host:
            return _refused(403, "origin", "requests from another site are refused")
        return await handler(request)

    async def _index(self, request: web.Request) -> web.StreamResponse:
        return web.FileResponse(str(STATIC / "index.html"))

    async def _websocket(self, request: web.Request) -> web.StreamResponse:
        ws = web.WebSocketResponse(heartbeat=20.0)
        await ws.prepare(request)
        page = _Page(ws)
        page.task = asyncio.create_task(page.pump())
        authorised = self._authorised(request)
        page.offer(msgspec.json.encode({"type": "hello", "robots": {}, "control": authorised}).decode())
        self._joining.append(page)
        try:
            async for message in ws:  # the page sends only its STOP's check-ins
                if message.type == WSMsgType.ERROR:
                    break
                if message.type == WSMsgType.TEXT:
                    self._page_estop(page, message.data, authorised)
        finally:
            self._drop(page)
            if page.holding:  # no more check-ins are relayed: the endpoint falls silent
                self._gone.add(page.station)
        return ws

    def _page_estop(self, page: _Page, text: str, authorised: bool) -> None:
        """The page's STOP is an e-stop endpoint `<client>/page-...` of every robot it may
        control while pressed, and while guarding (opt-in, with the right to control): the page
        checks in and the server relays each check-in, so a page that closes, loses its socket or
        stops checking in leaves the robots stopped. Its release and its unguarding leave.
        Anybody who sees the page may stop; releasing and guarding need the token."""
        try:
            data = msgspec.json.decode(text)
        except msgspec.DecodeError:
            return
        if not isinstance(data, dict) or data.get("type") != "estop":
            return
        station = data.get("station")
        if not isinstance(station, str) or PAGE_STATION.fullmatch(station) is None:
            return
        pressed = data.get("pressed") is True
        guard = data.get("guard") is True
        if not pressed and not authorised:
            return
        released = page.pressed and not pressed
        leave = not pressed and not guard
        page.station, page.pressed, page.holding = station, pressed, not leave
        self._gone.discard(station)
        self._relay(station, pressed, leave)
        if released:
            for gone_station in sorted(self._gone):
                self._relay(gone_station, False, True)
            self._gone.clear()

    def _relay(self, station: str, pressed: bool, leave: bool) -> None:
        robots = self.robots if self.robots is not None else sorted(self.view.robots)
        message = EStopCheckIn(self.client, PAGE_ESTOP_TIMEOUT_S, pressed, leave, station)
        for robot in robots:
            self.bus.publish(Keys(robot).estop_endpoint(self.client), message)

    def _authorised(self, request: web.Request) -> bool:
        if self.token is None:
            return True
        given = request.headers.get(TOKEN_HEADER) or request.query.get("token") or ""
        return hmac.compare_digest(given.encode(), self.token.encode())

    async def _submit(self, request: web.Request) -> web.StreamResponse:
        async def send(robot: str, body: bytes) -> Any:
            path = msgspec.structs.replace(decode(body, SubmitPath), client=self.client)
            key = Keys(robot).submit_as(self.client)
            reply = await self.bus.query(key, path, SubmitReply, timeout=self.timeout)
            if isinstance(reply, Accepted):
                self.view.remember(reply.command_id, path.figures)
                self.view.state_wanted.add(robot)
            return reply

        return await self._query(request, send)

    async def _control(self, request: web.Request) -> web.StreamResponse:
        async def send(robot: str, body: bytes) -> Any:
            control = msgspec.structs.replace(decode(body, ControlRequest), client=self.client)
            key = Keys(robot).control_as(self.client)
            reply = await self.bus.query(key, control, ControlReply, timeout=self.timeout)
            self.view.state_wanted.add(robot)
            return reply

        return await self._query(request, send)

    async def _query(
        self, request: web.Request, send: Callable[[str, bytes], Awaitable[Any]]
    ) -> web.StreamResponse:
        """Check the token and the body, send the documented query, answer with its reply as JSON
        (Accepted, Done or Rejected: a refusal names its field and rule)."""
        if not self._authorised(request):
            return _refused(401, "token", "missing or wrong: add ?token=... to the page's URL")
        if request.content_type != "application/json":
            return _refused(415, "content-type", "must be application/json")
        try:
            robot = check_robot(request.match_info["robot"])
            if self.robots is not None and robot not in self.robots:
                shown = ", ".join(self.robots)
                return _refused(403, "robot", f"{robot} is not one of this page's robots ({shown})")
            asked = time.monotonic()
            reply = await send(robot, await request.read())
        except InvalidInput as error:
            return _refused(400, error.field, error.rule)
        except NoReply as error:
            if self.view.robots.get(robot) is not None and "drive-model" in gone(self.view.robots[robot]):
                rule = (
                    f"the drive-model of {robot} is gone: nothing can be queued or controlled till it is back"
                )
            elif time.monotonic() - asked < error.timeout / 2:  # zenoh knew at once: nobody serves it
                rule = f"no drive-model of {robot} is on the bus (is `lejon run --robot {robot}` running?)"
            else:
                rule = f"the drive-model of {robot} did not answer within {error.timeout:g} s: it may be busy"
            return _refused(504, "robot", rule)
        except ErrorReply as error:
            return _refused(502, "robot", error.message)
        return web.Response(body=msgspec.json.encode(reply), content_type="application/json")


async def _close(ws: web.WebSocketResponse) -> None:
    await ws.close()


def _refused(status: int, field: str, rule: str) -> web.Response:
    body = msgspec.json.encode({"type": "rejected", "field": field, "rule": rule})
    return web.Response(status=status, body=body, content_type="application/json")
