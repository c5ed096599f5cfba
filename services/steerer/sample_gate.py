"""Which of the RCX's samples the steerer takes: a sequence number runs ahead only as far as the clock.

The RCX numbers its samples one per time base (seq), within a boot epoch. The steerer holds the
newest sample it answered and ignores older ones as stale; so one sample numbered far ahead (a
forged copy of the latest with seq + 10⁹, or a stray from another RCX with the same epoch) would
make every real sample after it stale, and every later figure fail for want of odometry. Here a
sample may run ahead only as far as the stream's clock has: the time bases that went by since the
stream's least delayed recent sample (of the last `PHASE_SAMPLES` taken), plus `JUMP_SLACK`;
beyond that it is refused (the steerer logs it) and the real stream goes on. The least delayed,
not the held one: a held sample taken late (a host that stalled, with the RCX's clock going on
and skipping the time bases it missed) must not make the stream's next samples look early, or
every one after would be refused as well. Should such a sample have been taken all the same (it
was the very first), a run of `BEHIND_RUN` consecutive samples behind it shows the stream is
elsewhere: the steerer rejoins it.

Pure: the caller passes its clock's `now` (seconds, monotonic).
"""

from __future__ import annotations

import enum
import math
from collections import deque

JUMP_SLACK = 10
"""Time bases a sample may run ahead beyond those that went by (late delivery, dropped samples)."""
BEHIND_RUN = 10
"""Consecutive samples (seq + 1 each) behind the held one after which the stream is followed."""
PHASE_SAMPLES = 64
"""The stream's clock is found from this many recent samples (a few seconds: a clock's drift is
microseconds in that time)."""


class Verdict(enum.Enum):
    TAKE = "take"
    """A newer sample within the clock's reach (or the first): answer it."""
    REPEAT = "repeat"
    """The held sample again (the RCX republishes it for a new steerer): the same answer."""
    STALE = "stale"
    """Older than the held one: ignored."""
    JUMP = "jump"
    """Further ahead than the clock allows: refused, loudly."""
    REJOIN = "rejoin"
    """The stream runs behind the held sample: the held one was not from it; follow the stream."""


class SampleGate:
    """The verdict on each sample, from the held sample's seq and the stream's clock."""

    def __init__(self, time_base_s: float) -> None:
        self.time_base_s = time_base_s
        self._origins: deque[float] = deque(maxlen=PHASE_SAMPLES)
        """When each recent sample's seq would have been 0 on this clock: its least is the stream's."""
        self._run = 0
        self._run_last: int | None = None
        self.refused = 0
        """Samples refused as jumps (JUMP)."""

    def allowed(self, held: int, now: float) -> int:
        """How far ahead of the held sample `held` a sample may be at `now`."""
        if not self._origins:
            return 1 + JUMP_SLACK
        due = math.floor((now - min(self._origins)) / self.time_base_s + 1e-9)  # the stream's seq now
        return 1 + max(due - held, 0) + JUMP_SLACK

    def verdict(self, held: int | None, seq: int, now: float) -> Verdict:
        if held is None:
            return Verdict.TAKE
        if seq == held:
            return Verdict.REPEAT
        if seq > held:
            self._run, self._run_last = 0, None
            if seq - held > self.allowed(held, now):
                self.refused += 1
                return Verdict.JUMP
            return Verdict.TAKE
        consecutive = self._run_last is not None and seq == self._run_last + 1
        self._run = self._run + 1 if consecutive else 1
        self._run_last = seq
        return Verdict.REJOIN if self._run >= BEHIND_RUN else Verdict.STALE

    def taken(self, seq: int, now: float, *, joined: bool = False) -> None:
        """Sample `seq` was taken (held) at `now`; `joined`: it begins a stream (the first, a new
        boot epoch, a rejoin), whose clock is found anew."""
        if joined:
            self._origins.clear()
        self._origins.append(now - seq * self.time_base_s)
        self._run, self._run_last = 0, None
