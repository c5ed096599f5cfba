"""E-stop endpoints (Spot SDK's E-Stop, IEC 60204-1 stop category 0): each must check in."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.clients import ClientId

ESTOP_TIMEOUT_MIN_S = 0.05
ESTOP_TIMEOUT_MAX_S = 60.0


class EStopCheckIn(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """On `estop/endpoint/<client>`, at least once per `timeout_s`: a missed check-in is a press.
    The first check-in registers the endpoint; `pressed` says whether it stops the robot now."""

    endpoint: ClientId
    """The client; it must be the last chunk of the key it comes on (else it is dropped), which the
    secure router grants only to that user."""
    timeout_s: Annotated[float, msgspec.Meta(ge=ESTOP_TIMEOUT_MIN_S, le=ESTOP_TIMEOUT_MAX_S)] = 1.0
    pressed: bool = False
    leave: bool = False
    """The endpoint unregisters (it need not check in any more); a press it made stays latched."""
    station: Annotated[str, msgspec.Meta(max_length=32, pattern=r"^[A-Za-z0-9_.-]*$")] = ""
    """One of several endpoints of this client (e.g. a tab of `lejon web`): `<endpoint>/<station>`."""

    @property
    def name(self) -> str:
        """The endpoint's name: the client, and its station if any."""
        return f"{self.endpoint}/{self.station}" if self.station else self.endpoint


class EStopResume(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """On `estop/resume`, from the drive-model when a client resumes: the latch is cleared once no
    endpoint is pressed or silent (a stop never ends by itself)."""

    by: ClientId = ""


EStopKind = Literal["stopped", "released", "resumed"]


class EStopEvent(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """On `estop/event/<service>`: what a service that enforces the stop (steerer, rcx) did."""

    kind: EStopKind
    service: str
    stopped_by: list[str] = []
    """The endpoints that are pressed or silent."""
    reason: str = ""
    seq: int = 0
    """The RCX sample at which the stop took effect (the steerer's braking answer)."""
