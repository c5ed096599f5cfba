"""The events' way out of the bus: FANOUT puts (lejon_bus.keys) leave the loop for one thread of
their own, which puts them in order with CongestionControl.BLOCK. A subscriber that stops reading
holds up that thread until zenoh closes its link, never the loop; beyond a bounded queue the puts
are dropped and counted."""

from __future__ import annotations

import collections
import contextlib
import logging
import threading
import time

import zenoh

log = logging.getLogger("lejon.bus")

FANOUT_CAPACITY = 65_536
"""FANOUT puts waiting for the fan-out thread; beyond, dropped and counted (a queue full of
cancelled figures, 10,000, times its events fits six times over)."""
HELD_PUT_S = 0.1
"""A FANOUT put that took this long was held up by a congested link (a subscriber that does not
read; zenoh closes such a link after blocking 5 s): counted and logged."""


class FanOut:
    """The FANOUT puts of one bus, off the loop: `put` (on the loop) never blocks; one thread puts
    them in order, with BLOCK. What cannot wait (`capacity` queued) is dropped and counted
    (`dropped`); the time the thread was held up by a congested link is summed (`held_s`, each put
    of at least HELD_PUT_S); the bus logs both, at most once a second (`report`)."""

    def __init__(self, capacity: int = FANOUT_CAPACITY) -> None:
        self.capacity = capacity
        self._items: collections.deque[tuple[zenoh.Publisher, bytes]] = collections.deque()
        self._ready = threading.Condition()
        self._closed = False
        self._in_flight = False
        """The thread is putting an item it took (under `_ready`)."""
        self.dropped = 0
        self.held_s = 0.0
        self._reported = (0, 0.0)
        self._thread = threading.Thread(target=self._run, name="lejon-bus fan-out", daemon=True)
        self._thread.start()

    def put(self, publisher: zenoh.Publisher, payload: bytes) -> bool:
        with self._ready:
            if self._closed or len(self._items) >= self.capacity:
                self.dropped += 1
                return False
            self._items.append((publisher, payload))
            self._ready.notify()
        return True

    def put_in_turn(self, publisher: zenoh.Publisher, payload: bytes) -> bool:
        """Queue a put of another policy behind the events still going out (True), so that a
        client reading both sees them in publication order; False when none are, and the caller
        puts it at once. Only the loop queues items, so nothing can start between this check and
        the caller's own put."""
        with self._ready:
            if not self._items and not self._in_flight:
                return False
            if self._closed or len(self._items) >= self.capacity:
                self.dropped += 1
                return True
            self._items.append((publisher, payload))
            self._ready.notify()
        return True

    def _run(self) -> None:
        while True:
            with self._ready:
                while not self._items and not self._closed:
                    self._ready.wait()
                if not self._items:
                    return
                publisher, payload = self._items.popleft()
                self._in_flight = True
            start = time.monotonic()
            with contextlib.suppress(zenoh.ZError):
                publisher.put(payload)
            with self._ready:
                self._in_flight = False
            if (took := time.monotonic() - start) >= HELD_PUT_S:
                self.held_s += took

    def report(self) -> None:
        """Log what was dropped since the last report (the loop calls it with its puts)."""
        counts = (self.dropped, self.held_s)
        if counts == self._reported:
            return
        dropped, held = counts[0] - self._reported[0], counts[1] - self._reported[1]
        self._reported = counts
        log.warning(
            "events: held up %.1f s by a subscriber that does not read (zenoh closes its link after 5 s; "
            "the loop goes on), %d dropped (%d waiting); a client asks drive/status for what it missed",
            held,
            dropped,
            self.pending(),
        )

    def pending(self) -> int:
        return len(self._items)

    def close(self, timeout: float) -> None:
        """Put what is queued (at most `timeout` seconds), then end the thread."""
        with self._ready:
            self._closed = True
            self._ready.notify()
        self._thread.join(timeout)
