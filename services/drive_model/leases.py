"""The lease on a robot (Spot SDK's lease): one holder at a time has the exclusive right to submit
and control; it lives by keep-alive and lapses `ttl_s` after the last one.

Pure: every call takes `now`, wall-clock seconds (the adapter's time.time()), so that a refusal can
say until when. Without a lease nothing is restricted (the daemon behaves as without leases).
"""

from __future__ import annotations

import datetime
from dataclasses import dataclass

from lejon_bus.errors import InvalidInput
from schemas.clients import (
    Lease,
    LeaseAcquire,
    LeaseEvent,
    LeaseKeepAlive,
    LeaseRequest,
    LeaseReturn,
    LeaseStatus,
    LeaseTake,
    OnLapse,
    Role,
)


@dataclass
class Holding:
    holder: str
    ttl_s: float
    on_lapse: OnLapse
    expires: float


def utc(seconds: float) -> str:
    """Wall-clock seconds as UTC ISO 8601, to the second."""
    moment = datetime.datetime.fromtimestamp(round(seconds), datetime.UTC)
    return moment.strftime("%Y-%m-%dT%H:%M:%SZ")


def name(client: str) -> str:
    return client or "an anonymous client"


class LeaseBook:
    def __init__(self) -> None:
        self.holding: Holding | None = None

    def lease(self, now: float) -> Lease | None:
        h = self.holding
        if h is None:
            return None
        return Lease(h.holder, max(0.0, h.expires - now), utc(h.expires), h.on_lapse, h.ttl_s)

    def held_by_other(self, client: str, now: float) -> str | None:
        """The rule of a refusal when another client holds the lease (None: it may go on)."""
        h = self.holding
        if h is None or h.holder == client:
            return None
        return (
            f"robot leased by {name(h.holder)} until {utc(h.expires)} ({max(0.0, h.expires - now):.1f} s "
            "more): wait for it, or ask a supervisor to take it"
        )

    def holds(self, client: str) -> bool:
        return self.holding is not None and self.holding.holder == client

    def lapse(self, now: float) -> Holding | None:
        """The holding that has just lapsed (its holder sent no keep-alive in time), if any."""
        h = self.holding
        if h is None or now < h.expires:
            return None
        self.holding = None
        return h

    def request(self, request: LeaseRequest, client: str, role: Role, now: float) -> list[LeaseEvent]:
        """Apply a lease request; InvalidInput (changing nothing) when it is refused."""
        if isinstance(request, LeaseStatus):
            return []
        h = self.holding
        if isinstance(request, LeaseAcquire | LeaseTake):
            if role == "observer":
                raise InvalidInput("client", f"{name(client)} is an observer and may not hold the lease")
            new = Holding(client, request.ttl_s, request.on_lapse, now + request.ttl_s)
            if isinstance(request, LeaseAcquire):
                if h is not None and h.holder != client:
                    raise InvalidInput("lease", self.held_by_other(client, now) or "")
                self.holding = new
                return (
                    [] if h is not None else [LeaseEvent("acquired", client, client, lease=self.lease(now))]
                )
            if role != "supervisor":
                raise InvalidInput(
                    "client", f"only a supervisor may take the lease; {name(client)}'s role is {role}"
                )
            self.holding = new
            if h is None or h.holder == client:
                return [LeaseEvent("acquired", client, client, lease=self.lease(now))]
            reason = f"taken by {name(client)} (supervisor)"
            return [LeaseEvent("taken", h.holder, client, reason, self.lease(now))]
        if h is None or h.holder != client:
            whose = f"{name(h.holder)} does" if h is not None else "nobody does"
            raise InvalidInput("lease", f"{name(client)} does not hold the lease ({whose})")
        if isinstance(request, LeaseKeepAlive):
            h.expires = now + h.ttl_s
            return []
        assert isinstance(request, LeaseReturn)
        self.holding = None
        return [LeaseEvent("returned", client, client)]
