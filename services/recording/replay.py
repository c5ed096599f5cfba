"""`lejon replay`: a recording's bus messages published back at their recorded pace (or N× it),
under their own robot's name or another's, so `lejon web`, `lejon watch` and any zenoh client see
them as live.

The schedule is pure (`schedule`): which messages (`--keys`, `--until`), under which key
(`--robot`), at which offset from the start (the log times' differences divided by the speed).
`replay` only waits for each offset on the loop's clock and puts the payload, unchanged, with the
key's own delivery policy. The Foxglove topics of a recording are not replayed (they are derived;
`lejon foxglove` derives them again from the bus).
"""

from __future__ import annotations

import asyncio
import fnmatch
from collections.abc import Awaitable, Callable, Sequence
from dataclasses import dataclass

from lejon_bus.bridge import Bus
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Delivery, delivery_of
from services.recording.channels import rename
from services.recording.read import Recording

NS_PER_S = 1e9


@dataclass(frozen=True)
class Scheduled:
    at_s: float
    """Seconds after the replay's start."""
    key: str
    payload: bytes


def matches(key: str, pattern: str) -> bool:
    """`--keys`: a glob on the whole key (`lejon/*/rcx/*`) or on what follows `lejon/<robot>/`
    (`rcx/*`, `drive/event/*`); `*` also crosses a `/`."""
    parts = key.split("/", 2)
    return fnmatch.fnmatchcase(key, pattern) or (len(parts) == 3 and fnmatch.fnmatchcase(parts[2], pattern))


def schedule(
    recording: Recording,
    robot: str | None = None,
    speed: float = 1.0,
    until_s: float | None = None,
    keys: str | None = None,
) -> list[Scheduled]:
    """The messages to publish, in file order, each at its offset: (log time − the first's) / speed,
    the first message at 0; `until_s` in recorded seconds; `robot` renames a one-robot recording."""
    if not speed > 0:
        raise InvalidInput("speed", f"must be a positive factor, got {speed}")
    if until_s is not None and until_s < 0:
        raise InvalidInput("until", f"must be at least 0 seconds, got {until_s}")
    messages = recording.bus()
    if robot is not None and len(recording.robots()) > 1:
        raise InvalidInput(
            "robot", f"the recording holds {len(recording.robots())} robots; --robot renames one"
        )
    if not messages:
        return []
    start = messages[0].log_time_ns
    out = []
    for m in messages:
        recorded_s = (m.log_time_ns - start) / NS_PER_S
        if until_s is not None and recorded_s > until_s:
            break
        if keys is not None and not matches(m.key, keys):
            continue
        out.append(Scheduled(recorded_s / speed, rename(m.key, robot) if robot else m.key, m.payload))
    return out


async def replay(
    bus: Bus,
    plan: Sequence[Scheduled],
    sleep: Callable[[float], Awaitable[object]] = asyncio.sleep,
    clock: Callable[[], float] | None = None,
) -> int:
    """Publish `plan` on `bus`, each message at its offset from now; the number published. Events
    too are put from here, in file order (not through the fan-out thread, which would let the
    keys put at once overtake them): a subscriber sees the recorded order."""
    now = clock or asyncio.get_running_loop().time
    started = now()
    for item in plan:
        wait = started + item.at_s - now()
        if wait > 0:
            await sleep(wait)
        in_order = Delivery.RELIABLE if delivery_of(item.key) is Delivery.FANOUT else None
        bus.put_raw(item.key, item.payload, in_order)
    return len(plan)
