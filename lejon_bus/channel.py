"""The thread → loop hand-off of the bus: a bounded queue that zenoh's threads fill and the asyncio
loop drains, with the key's overflow policy (`Delivery`, lejon_bus.keys).

`push` runs on any thread and wakes the loop once per batch (`loop.call_soon_threadsafe`), never
blocking on the loop: RELIABLE blocks the pushing thread while the queue is full (backpressure,
nothing dropped), LATEST drops the oldest item (counted in `dropped`). `push_local` is the loop's
own publication and never blocks. A closed channel takes nothing and never wakes a closed loop.
"""

from __future__ import annotations

import asyncio
import collections
import threading
from typing import Generic, TypeVar

from lejon_bus.keys import Delivery

T = TypeVar("T")


class Channel(Generic[T]):
    """A bounded thread → loop queue; `push` runs on any thread, the rest on the loop."""

    def __init__(self, loop: asyncio.AbstractEventLoop, delivery: Delivery, capacity: int) -> None:
        self._loop = loop
        self.delivery = delivery
        self.capacity = capacity
        self._items: collections.deque[T] = collections.deque()
        self._lock = threading.Lock()
        self._space = threading.Semaphore(capacity)
        self._wake_pending = False
        self._ready = asyncio.Event()
        self._closed = False
        self._overdraft = 0
        """RELIABLE items taken by `push_local` beyond the capacity, not yet read."""
        self.dropped = 0
        """LATEST only: how many oldest messages were dropped for newer ones."""

    def push(self, item: T) -> bool:
        """Hand an item to the loop; False once closed (the item is not taken)."""
        if self.delivery is Delivery.RELIABLE:
            while not self._space.acquire(timeout=0.1):
                if self._closed or self._loop.is_closed():  # nobody will ever read: do not hang zenoh
                    return False
        with self._lock:
            if not self._append(item):
                return False
            if self._wake_pending:
                return True
            self._wake_pending = True
        self._wake_loop()
        return True

    def push_local(self, item: T) -> bool:
        """`push` from the loop itself (a publication of this bus): never blocks; a full RELIABLE
        queue takes the item beyond its capacity rather than stall the loop that reads it."""
        if self.delivery is Delivery.RELIABLE and not self._space.acquire(blocking=False):
            self._overdraft += 1
        with self._lock:
            if not self._append(item):
                return False
        self._ready.set()
        return True

    def _append(self, item: T) -> bool:
        """Under the lock: queue the item (LATEST drops the oldest when full); False once closed."""
        if self._closed:
            return False
        if self.delivery is Delivery.LATEST and len(self._items) >= self.capacity:
            self._items.popleft()
            self.dropped += 1
        self._items.append(item)
        return True

    def _release(self) -> None:
        """One RELIABLE item was taken: give its place back (or pay off an overdraft)."""
        with self._lock:
            if self._overdraft:
                self._overdraft -= 1
                return
        self._space.release()

    def _wake_loop(self) -> None:
        try:
            if not self._loop.is_closed():
                self._loop.call_soon_threadsafe(self._wake)
        except RuntimeError:  # the loop closed between the check and the call
            pass

    def _wake(self) -> None:
        with self._lock:
            self._wake_pending = False
        self._ready.set()

    def get_nowait(self) -> T | None:
        with self._lock:
            if not self._items:
                return None
            item = self._items.popleft()
        if self.delivery is Delivery.RELIABLE:
            self._release()
        return item

    async def get(self) -> T:
        """The next item; StopAsyncIteration once closed and drained."""
        while True:
            with self._lock:
                if self._items:
                    item = self._items.popleft()
                    break
                if self._closed:
                    raise StopAsyncIteration
                self._ready.clear()
            await self._ready.wait()
        if self.delivery is Delivery.RELIABLE:
            self._release()
        return item

    def close(self) -> list[T]:
        """Stop taking items; wakes the reader; returns what was never read."""
        with self._lock:
            self._closed = True
            left = list(self._items)
            self._items.clear()
            wake = not self._wake_pending
            self._wake_pending = True
        if wake:
            self._wake_loop()
        return left

    def __len__(self) -> int:
        return len(self._items)
