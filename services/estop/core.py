"""The e-stop's rules, kept alike by every service that enforces them (steerer, rcx, drive-model).

Pure: each call takes the time it happens at (any monotonic clock, in seconds). The robot is
stopped while any registered endpoint is pressed or silent (no check-in within its timeout), and
stays stopped (latched) after the last one is released until a client resumes: a stop never
ends by itself (IEC 60204-1, stop category 0; Spot's E-Stop endpoints).
"""

from __future__ import annotations

from dataclasses import dataclass

from schemas.estop import EStopCheckIn

RESUME_GRACE_S = 1.0
"""A resume that comes before the release it follows (they travel on different keys, from
different sessions): applied when that release comes within this long, never later."""


@dataclass
class _Endpoint:
    timeout_s: float
    last_s: float
    pressed: bool = False
    silent: bool = False


class EStopCore:
    def __init__(self) -> None:
        self._endpoints: dict[str, _Endpoint] = {}
        self._latched = False
        self._pending: float | None = None
        """When a resume came that an endpoint still held (RESUME_GRACE_S)."""
        self.reason = ""
        """Why the robot is stopped, for the log and the events."""

    @property
    def stopped(self) -> bool:
        """Motion is refused: an endpoint is pressed or silent, or the latch has not been resumed."""
        return self._latched

    @property
    def stopping(self) -> list[str]:
        """The endpoints that hold the stop now (pressed or silent), sorted."""
        return sorted(name for name, e in self._endpoints.items() if e.pressed or e.silent)

    @property
    def endpoints(self) -> list[str]:
        return sorted(self._endpoints)

    def check_in(self, message: EStopCheckIn, now: float) -> bool:
        """A check-in, press, release or leave; True when it stops a robot that was not stopped."""
        was = self._latched
        name = message.name
        if message.leave:
            endpoint = self._endpoints.pop(name, None)
            if message.pressed:
                self._pending = None
                self._stop(f"{name} pressed the e-stop and left")
            elif endpoint is not None and (endpoint.pressed or endpoint.silent):
                self._stop(f"{name} left while it held the e-stop")
                if self._pending is not None and not self.stopping and now - self._pending <= RESUME_GRACE_S:
                    self._latched, self.reason = False, ""
                self._pending = None
            return not was and self._latched
        endpoint = self._endpoints.setdefault(name, _Endpoint(message.timeout_s, now))
        endpoint.timeout_s, endpoint.last_s = message.timeout_s, now
        endpoint.silent = False
        endpoint.pressed = message.pressed
        if message.pressed:
            self._pending = None
            self._stop(f"{name} pressed the e-stop")
        elif self._pending is not None and not self.stopping:
            if now - self._pending <= RESUME_GRACE_S:
                self._latched, self.reason = False, ""
            self._pending = None
        return not was and self._latched

    def tick(self, now: float) -> list[str]:
        """The endpoints that have just gone silent (each stops the robot)."""
        lapsed = []
        for name, endpoint in self._endpoints.items():
            if not endpoint.silent and now - endpoint.last_s > endpoint.timeout_s:
                endpoint.silent = True
                lapsed.append(name)
        if lapsed:
            names = ", ".join(lapsed)
            self._stop(f"e-stop endpoint {names} did not check in within its timeout")
        return lapsed

    def resume(self, now: float | None = None) -> bool:
        """A client resumes: the latch clears only when no endpoint holds the stop. With `now`, a
        resume that an endpoint still holds clears it if that endpoint's release follows within
        RESUME_GRACE_S (the release may be overtaken by the resume that followed it)."""
        if self.stopping:
            self._pending = now
            return False
        self._latched, self.reason = False, ""
        return True

    def _stop(self, reason: str) -> None:
        if not self._latched:
            self.reason = reason
        self._latched = True
