"""The e-stop on the bus for one service: it follows `estop/endpoint/*` and `estop/resume` and
says on `estop/event/<service>` when the stop takes effect, is released and is resumed.

The service asks `stopped()` where it acts (the steerer on every sample, the RCX on every time
base): so a press or a silent endpoint stops the motors within one time base, and does so
without the drive-model (it is not in the way: the stop does not queue behind paths)."""

from __future__ import annotations

import logging
from collections.abc import Callable

from lejon_bus.bridge import Bus, Raw
from lejon_bus.codec import decode
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Keys
from schemas.estop import EStopCheckIn, EStopEvent, EStopKind, EStopResume
from services.estop.core import EStopCore

log = logging.getLogger("lejon.estop")


def checked(raw: Raw) -> EStopCheckIn | None:
    """The check-in on `estop/endpoint/<client>`, if it names that client (None: dropped, logged):
    a client may put only on its own key behind the secure router, so nobody releases another's."""
    try:
        message = decode(raw.payload, EStopCheckIn)
    except InvalidInput as error:
        log.warning("refused check-in on %s: %s: %s", raw.key, error.field, error.rule)
        return None
    if raw.key.rsplit("/", 1)[-1] != message.endpoint:
        log.warning("check-in of %r on %s dropped: not that client's key", message.endpoint, raw.key)
        return None
    return message


class EStopGuard:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        service: str,
        on_stop: Callable[[], None] | None = None,
        on_resume: Callable[[], None] | None = None,
    ) -> None:
        self.bus = bus
        self.keys = keys
        self.service = service
        self.core = EStopCore()
        self.on_stop = on_stop
        """Called on the loop when the robot becomes stopped (e.g. to brake at once)."""
        self.on_resume = on_resume
        """Called on the loop when the stop is resumed (e.g. to answer a held sample again)."""
        self.seq = 0
        """The RCX sample the service handles now: the `seq` of its events."""

    def start(self) -> None:
        bus, keys = self.bus, self.keys
        bus.handle(bus.subscribe_raw(keys.estop_endpoints), self._raw_check_in, f"{self.service} estop")
        bus.handle(bus.subscribe(keys.estop_resume, EStopResume), self._resume, f"{self.service} resume")

    def stopped(self) -> bool:
        """Whether motion is refused now (silent endpoints are found here)."""
        was = self.core.stopped
        if self.core.tick(self.bus.loop.time()) and not was:
            self._stopped()
        return self.core.stopped

    def _raw_check_in(self, raw: Raw) -> None:
        message = checked(raw)
        if message is not None:
            self._check_in(message)

    def _check_in(self, message: EStopCheckIn) -> None:
        released = message.name in self.core.stopping and not message.pressed
        was = self.core.stopped
        if self.core.check_in(message, self.bus.loop.time()):
            self._stopped()
        elif released and self.core.stopped:
            self._event("released", f"{message.name} released the e-stop")
        elif released and was:  # the resume came first (RESUME_GRACE_S)
            self._event("released", f"{message.name} released the e-stop")
            self._resumed("a client")

    def _resume(self, message: EStopResume) -> None:
        if self.core.stopped and self.core.resume(self.bus.loop.time()):
            self._resumed(message.by or "a client")

    def _resumed(self, by: str) -> None:
        self._event("resumed", f"resumed by {by}")
        if self.on_resume is not None:
            self.on_resume()

    def _stopped(self) -> None:
        log.warning("%s: e-stop: %s", self.service, self.core.reason)
        if self.on_stop is not None:
            self.on_stop()
        self._event("stopped", self.core.reason)

    def _event(self, kind: EStopKind, reason: str) -> None:
        event = EStopEvent(kind, self.service, self.core.stopping, reason, self.seq)
        self.bus.publish(self.keys.estop_event(self.service), event)
