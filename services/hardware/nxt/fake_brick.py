"""The fake NXT brick: `firmware.Firmware` on the wall clock behind the links nxt-python speaks.

- socket (nxt-python's socket backend, as `nxt-server` serves it): raw telegrams on TCP, the
  client opens with 0x98 and reads the connection type as ASCII ("usb"), 0x99 closes; each reply
  is one send (the client takes it with one recv). Telegrams that arrive together are split by
  their lengths (`firmware.Telegrams`), which nxt-server does not do.
- devfile (nxt-python's devfile backend, as the Bluetooth serial port frames): every telegram and
  reply behind a 2-byte little-endian length, here on a pty whose path the client opens.

One reply per telegram that asks for one, in order. A `Latency` model delays each telegram's
effect by half a round trip from its arrival and its reply by the other half (telegrams in flight
overlap, as on a link), keeps a gap between telegrams (the
Bluetooth module's 30 ms rule), drops telegrams at random, and `cut()` takes the link away (the
brick runs on: its motors stop only by their tacho limits).
"""

from __future__ import annotations

import contextlib
import logging
import os
import pty
import queue
import random
import select
import socket
import struct
import threading
import time
import tty
from collections.abc import Callable
from dataclasses import dataclass

from schemas.common import Pose
from schemas.profile import DriveParameters
from services.hardware.nxt.firmware import SLICE_MS, BrickIdentity, Firmware, Telegrams, Wiring

log = logging.getLogger("lejon.fake-nxt")

HANDSHAKE, GOODBYE = 0x98, 0x99


@dataclass(frozen=True)
class Latency:
    """The link's timing: `request_ms` a round trip (uniform between the two), `gap_ms` the least
    time between two telegrams the brick takes, `drop` the chance a telegram is lost."""

    request_ms: tuple[float, float] = (0.0, 0.0)
    gap_ms: float = 0.0
    drop: float = 0.0

    def __post_init__(self) -> None:
        lo, hi = self.request_ms
        if not 0.0 <= lo <= hi:
            raise ValueError("request_ms: must be 0 <= low <= high")
        if self.gap_ms < 0 or not 0.0 <= self.drop < 1.0:
            raise ValueError("gap_ms must be >= 0 and drop in [0, 1)")


LATENCIES = {
    "none": Latency(),
    "usb": Latency((10.0, 20.0)),
    "bluetooth": Latency((100.0, 150.0), gap_ms=30.0),
}
"""USB 10–20 ms a request; Bluetooth 100–150 ms and 30 ms between telegrams (nxt-python #10 and
the Bluetooth Developer Kit's note on the module's latency)."""


class FakeBrick:
    """A brick with a simulated robot on two of its outputs; serve it on a socket or a pty."""

    def __init__(
        self,
        robot: DriveParameters,
        latency: Latency | None = None,
        *,
        wiring: Wiring | None = None,
        seed: int = 0,
        noise: bool = True,
        identity: BrickIdentity | None = None,
        rotation_start: int = 0,
    ) -> None:
        self.firmware = Firmware(robot, wiring, seed, noise, identity, rotation_start)
        self.latency = latency or Latency()
        self._random = random.Random(seed)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._cut = threading.Event()
        self._t0 = time.monotonic()
        self._threads: list[threading.Thread] = []
        self._closers: list[object] = []
        self.requests = 0
        self.dropped = 0
        self._spawn(self._clock, "fake-nxt clock")

    # -- the brick's own time ---------------------------------------------------------------------

    def now_ms(self) -> float:
        return (time.monotonic() - self._t0) * 1000.0

    def _clock(self) -> None:
        while not self._stop.wait(SLICE_MS / 1000.0):
            with self._lock:
                self.firmware.advance(self.now_ms())

    def true_pose(self) -> tuple[float, Pose]:
        with self._lock:
            self.firmware.advance(self.now_ms())
            return self.firmware.time_ms, self.firmware.true_pose()

    def _spawn(self, target: object, name: str, *args: object) -> None:
        assert callable(target)
        thread = threading.Thread(target=target, args=args, name=name, daemon=True)
        thread.start()
        self._threads.append(thread)

    # -- telegrams over any link ------------------------------------------------------------------

    def _serve_telegram(self, telegram: bytes, arrived: float, last: float) -> tuple[bytes | None, float]:
        """Wait out the latency, execute; (the reply or None, when the brick took it)."""
        lo, hi = self.latency.request_ms
        half = self._random.uniform(lo, hi) / 2000.0
        taken = max(arrived + half, last + self.latency.gap_ms / 1000.0)
        self._sleep_until(taken)
        self.requests += 1
        if self.latency.drop and self._random.random() < self.latency.drop:
            self.dropped += 1
            return None, taken
        with self._lock:
            self.firmware.advance(self.now_ms())
            reply = self.firmware.handle(telegram)
        if reply is not None:
            self._sleep_until(time.monotonic() + half)
        return reply, taken

    def _sleep_until(self, when: float) -> None:
        delay = when - time.monotonic()
        if delay > 0:
            self._stop.wait(delay)

    # -- socket: raw telegrams, 0x98 handshake -----------------------------------------------------

    def serve_socket(self, host: str = "127.0.0.1", port: int = 0) -> tuple[str, int]:
        """Listen (port 0: a free one); returns the address bound."""
        server = socket.create_server((host, port))
        server.settimeout(0.2)
        self._closers.append(server)
        self._spawn(self._accept, "fake-nxt socket", server)
        bound = server.getsockname()
        return str(bound[0]), int(bound[1])

    def _accept(self, server: socket.socket) -> None:
        while not self._stop.is_set():
            try:
                channel, peer = server.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            if self._cut.is_set():
                channel.close()
                continue
            log.info("connection from %s:%d", *peer[:2])
            channel.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            self._closers.append(channel)
            self._spawn(self._serve_channel, "fake-nxt channel", channel)

    def _answer(self, inbox: queue.Queue[tuple[float, bytes] | None], send: Callable[[bytes], None]) -> None:
        """Serve the telegrams in the order they arrived, each from its own arrival time (so the
        link's latency overlaps as a link's does), and send the replies."""
        last = 0.0
        while (item := inbox.get()) is not None and not self._stop.is_set():
            arrived, telegram = item
            reply, last = self._serve_telegram(telegram, arrived, last)
            if self._cut.is_set():
                return
            if reply is not None:
                with contextlib.suppress(OSError):
                    send(reply)

    def _serve_channel(self, channel: socket.socket) -> None:
        split = Telegrams()
        inbox: queue.Queue[tuple[float, bytes] | None] = queue.Queue()
        self._spawn(self._answer, "fake-nxt answers", inbox, channel.sendall)
        channel.settimeout(0.2)
        with contextlib.closing(channel):
            while not self._stop.is_set() and not self._cut.is_set():
                try:
                    data = channel.recv(1024)
                except TimeoutError:
                    continue
                except OSError:
                    break
                if not data:
                    break
                arrived = time.monotonic()
                while data and data[0] in (HANDSHAKE, GOODBYE) and not split.buffer:
                    if data[0] == GOODBYE:
                        inbox.put(None)
                        return
                    channel.sendall(b"usb")  # the connection type nxt-server passes on
                    data = data[1:]
                for telegram in split.feed(data):
                    inbox.put((arrived, telegram))
        inbox.put(None)

    # -- devfile: 2-byte length prefix, on a pty ---------------------------------------------------

    def serve_pty(self) -> str:
        """A pty for nxt-python's devfile backend; returns the path to open."""
        master, slave = pty.openpty()
        tty.setraw(master)
        path = os.ttyname(slave)
        self._closers.append(master)
        self._closers.append(slave)
        self._spawn(self._serve_pty, "fake-nxt pty", master)
        return path

    def _serve_pty(self, master: int) -> None:
        buffer = bytearray()
        inbox: queue.Queue[tuple[float, bytes] | None] = queue.Queue()
        self._spawn(self._answer, "fake-nxt answers", inbox,
                    lambda reply: os.write(master, struct.pack("<H", len(reply)) + reply))  # fmt: skip
        while not self._stop.is_set() and not self._cut.is_set():
            try:  # close() may have closed the pty under this thread's select
                ready, _, _ = select.select([master], [], [], 0.2)
                if not ready:
                    continue
                data = os.read(master, 1024)
            except (OSError, ValueError):
                break
            arrived = time.monotonic()
            buffer += data
            while len(buffer) >= 2:
                (length,) = struct.unpack_from("<H", buffer)
                if len(buffer) < 2 + length:
                    break
                inbox.put((arrived, bytes(buffer[2 : 2 + length])))
                del buffer[: 2 + length]
        inbox.put(None)

    # -- the link goes away; the end ----------------------------------------------------------------

    def cut(self) -> None:
        """The link goes away (out of range, cable pulled): nothing more is heard or answered."""
        self._cut.set()

    def close(self) -> None:
        self._stop.set()
        for closer in self._closers:
            with contextlib.suppress(OSError):
                if isinstance(closer, int):
                    os.close(closer)
                elif isinstance(closer, socket.socket):
                    closer.close()
        for thread in self._threads:
            thread.join(timeout=1.0)

    def __enter__(self) -> FakeBrick:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
