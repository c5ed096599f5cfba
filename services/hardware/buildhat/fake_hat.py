"""A fake Build HAT on a pty: `HatFirmware` on the wall clock behind a serial line's delays.

The host opens the pty's path as it would `/dev/serial0` (`Hat(device=path)`). One thread owns
the pty's master side: it reads command lines, hands each to the firmware when the line's bytes
have crossed the modelled link, steps the physics every 10 ms and writes the firmware's lines
back as they come due. The link model (`Link`):

- each line takes its bytes' time on the wire, 10 bits a byte at 115200 baud (PROTOCOL: 8N1,
  115200, no flow control), one line after another in each direction (a UART cannot reorder);
- plus the HAT's own latency and a seeded uniform jitter on every line;
- a report line may be lost (noise on the wire) with a given probability;
- the link can go away (`go_silent`): nothing crosses in either direction, while the HAT keeps
  driving its motors at their last setpoint, as its firmware does without a host.

Writes never block: with no reader on the pty the lines are dropped, as a UART transmits into
nothing. A pty's slave stays open here, so a host can close and reopen the path (a restart).
"""

from __future__ import annotations

import contextlib
import importlib.util
import logging
import os
import random
import select
import threading
import time
import tty
from collections import deque
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import Literal

from schemas.profile import DriveParameters
from schemas.rcx import TruthPose
from services.hardware.buildhat.firmware import HatFirmware

log = logging.getLogger("lejon.fake-hat")

BAUD = 115200
BITS_PER_BYTE = 10
"""8N1: a start bit, eight data bits, a stop bit."""


def library_firmware_version() -> int:
    """The firmware version the installed `buildhat` library ships (its `data/version`): a HAT
    that answers another one gets a GPIO reset and a firmware upload (LIBRARY
    `serinterface.BuildHAT.__init__`), which a fake must never be asked for."""
    spec = importlib.util.find_spec("buildhat")
    if spec is None or spec.origin is None:
        raise RuntimeError("the buildhat library is not installed: pip install 'buildhat>=0.9.0'")
    return int((Path(spec.origin).parent / "data" / "version").read_text().strip())


@dataclass(frozen=True)
class Link:
    """The serial link's delays and losses (see the module's docstring)."""

    baud: int = BAUD
    latency_ms: float = 1.0
    """The HAT's own time to answer or report, on top of the bytes' time on the wire."""
    jitter_ms: float = 0.5
    """Uniform 0..jitter added to each line."""
    drop: float = 0.0
    """Probability that a report line (a `P<n>C`/`P<n>M` line) is lost."""
    seed: int = 0


class FakeHat:
    """A fake HAT with the simulated robot behind it; a context manager (start/stop its thread)."""

    def __init__(
        self,
        profile: DriveParameters,
        *,
        link: Link = Link(),
        seed: int = 0,
        noise: bool = True,
        version: int | None = None,
        mirrored: Literal["left", "right", "none"] = "left",
        initial_position: int = 0,
    ) -> None:
        self.profile = profile
        self.link = link
        self._version = version
        self._firmware_args = {"seed": seed, "noise": noise, "mirrored": mirrored}
        self._initial_position = initial_position
        self._random = random.Random(link.seed)
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._running = False
        self._silent = False
        self._master = -1
        self._slave = -1
        self.path = ""
        self.firmware: HatFirmware | None = None
        self._incoming: deque[tuple[float, str]] = deque()
        self._outgoing: deque[tuple[float, bytes]] = deque()
        self._in_free = 0.0
        self._out_free = 0.0
        self._partial = b""
        self.lines_in = 0
        self.lines_out = 0
        self.reports_dropped = 0
        self.report_times: dict[int, list[float]] = {}
        """Monotonic time each report line of a port went onto the pty (for measuring its age)."""
        self.record_reports = False

    # -- life ------------------------------------------------------------------------------------
    def start(self) -> FakeHat:
        master, slave = os.openpty()
        tty.setraw(slave)  # no line discipline: bytes as the UART carries them
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.path = os.ttyname(slave)
        version = self._version if self._version is not None else library_firmware_version()
        self.firmware = HatFirmware(
            self.profile,
            version=version,
            seed=int(self._firmware_args["seed"]),
            noise=bool(self._firmware_args["noise"]),
            mirrored=self._firmware_args["mirrored"],  # type: ignore[arg-type]
            initial_position=self._initial_position,
            start=time.monotonic(),
        )
        self._running = True
        self._thread = threading.Thread(target=self._serve, name="fake-hat", daemon=True)
        self._thread.start()
        log.info("fake Build HAT on %s", self.path)
        return self

    def stop(self) -> None:
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for fd in (self._master, self._slave):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._master = self._slave = -1

    def __enter__(self) -> FakeHat:
        return self.start()

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType | None
    ) -> None:
        self.stop()

    def go_silent(self, silent: bool = True) -> None:
        """The link goes away (or comes back): nothing crosses; the motors keep their setpoints."""
        with self._lock:
            self._silent = silent
            if silent:
                self._incoming.clear()
                self._outgoing.clear()

    def truth(self) -> TruthPose:
        with self._lock:
            assert self.firmware is not None
            return self.firmware.truth()

    def motor_state(self) -> list[tuple[str, float]]:
        """Each port's controller and its setpoint now (what the HAT drives, for a test to see)."""
        with self._lock:
            assert self.firmware is not None
            now = time.monotonic()
            return [(p.controller, p.setpoint.at(now)) for p in self.firmware.ports]

    # -- the thread ------------------------------------------------------------------------------
    def _wire_s(self, size: int) -> float:
        return size * BITS_PER_BYTE / self.link.baud

    def _delay_s(self) -> float:
        return (self.link.latency_ms + self._random.uniform(0.0, self.link.jitter_ms)) / 1000.0

    def _serve(self) -> None:
        assert self.firmware is not None
        firmware = self.firmware
        while self._running:
            now = time.monotonic()
            due = [firmware.time + 0.010]
            if self._incoming:
                due.append(self._incoming[0][0])
            if self._outgoing:
                due.append(self._outgoing[0][0])
            timeout = max(0.0, min(due) - now)
            try:
                readable, _, _ = select.select([self._master], [], [], min(timeout, 0.05))
            except (OSError, ValueError):
                return
            now = time.monotonic()
            with self._lock:
                if readable:
                    self._receive(now)
                while self._incoming and self._incoming[0][0] <= now:
                    at, line = self._incoming.popleft()
                    self._send(firmware.command(line, at), now)
                self._send(firmware.advance(now), now)
                self._transmit(now)

    def _receive(self, now: float) -> None:
        try:
            data = os.read(self._master, 4096)
        except OSError:  # no host has the pty open
            return
        if self._silent:
            return
        self._partial += data
        *lines, self._partial = self._partial.replace(b"\n", b"\r").split(b"\r")
        for raw in lines:
            if not raw.strip():
                continue
            self._in_free = max(self._in_free, now) + self._wire_s(len(raw) + 1)
            self._incoming.append((self._in_free + self._delay_s(), raw.decode("ascii", "replace")))
            self.lines_in += 1

    def _send(self, lines: list[str], now: float) -> None:
        if self._silent:
            return
        for line in lines:
            if line[:1] == "P" and line[2:3] in ("C", "M") and self._random.random() < self.link.drop:
                self.reports_dropped += 1
                continue
            data = (line + "\r\n").encode()
            start = max(self._out_free, now + self._delay_s())
            self._out_free = start + self._wire_s(len(data))
            self._outgoing.append((self._out_free, data))

    def _transmit(self, now: float) -> None:
        while self._outgoing and self._outgoing[0][0] <= now:
            _, data = self._outgoing.popleft()
            try:
                os.write(self._master, data)
            except BlockingIOError:  # nobody reads: the line is gone, as on a UART
                continue
            except OSError:
                continue
            self.lines_out += 1
            if self.record_reports and data[:1] == b"P" and data[2:3] == b"C":
                self.report_times.setdefault(data[1] - ord("0"), []).append(time.monotonic())
