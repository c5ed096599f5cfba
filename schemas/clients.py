"""Who is asking: client identities, roles and the lease on a robot (Spot SDK's lease, 18 pp.)."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.common import NonNegativeFloat

ClientId = Annotated[str, msgspec.Meta(max_length=64, pattern=r"^([A-Za-z0-9_.-][A-Za-z0-9_.@-]{0,63})?$")]
"""A client's name, one key chunk (`alice`, `bob@lab-3`); "" is the anonymous client of a request
that names nobody (an older client). Behind the secure router the name is the key chunk the
router lets only that user query on (`drive/submit/<client>`), so it cannot be forged."""
ANONYMOUS = ""

Role = Literal["observer", "operator", "supervisor"]
"""observer: reads state, status, events; operator: submits and controls its own paths;
supervisor: also others' paths, and may take a lease from its holder."""

OnLapse = Literal["finish", "stop"]
"""What the running figure of a lapsed lease's holder does: finish the figure (the rest of its path
is cancelled), or stop now (cancelled at once)."""

LEASE_TTL_MAX_S = 3600.0


class LeaseAcquire(msgspec.Struct, frozen=True, tag="acquire", tag_field="type", forbid_unknown_fields=True):
    """Take the lease when nobody holds it (or renew one's own)."""

    ttl_s: Annotated[float, msgspec.Meta(gt=0, le=LEASE_TTL_MAX_S)] = 10.0
    """The lease lapses this long after the last acquire or keep-alive."""
    on_lapse: OnLapse = "stop"
    client: ClientId = ANONYMOUS


class LeaseTake(msgspec.Struct, frozen=True, tag="take", tag_field="type", forbid_unknown_fields=True):
    """A supervisor takes the lease from its holder, who is told (LeaseEvent `taken`)."""

    ttl_s: Annotated[float, msgspec.Meta(gt=0, le=LEASE_TTL_MAX_S)] = 10.0
    on_lapse: OnLapse = "stop"
    client: ClientId = ANONYMOUS


class LeaseKeepAlive(
    msgspec.Struct, frozen=True, tag="keep-alive", tag_field="type", forbid_unknown_fields=True
):
    client: ClientId = ANONYMOUS


class LeaseReturn(msgspec.Struct, frozen=True, tag="return", tag_field="type", forbid_unknown_fields=True):
    """Give the lease back: the holder's paths go on (nobody holds it: anyone may queue again)."""

    client: ClientId = ANONYMOUS


class LeaseStatus(msgspec.Struct, frozen=True, tag="status", tag_field="type", forbid_unknown_fields=True):
    client: ClientId = ANONYMOUS


LeaseRequest = LeaseAcquire | LeaseTake | LeaseKeepAlive | LeaseReturn | LeaseStatus


class Lease(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    holder: str
    expires_in_s: NonNegativeFloat
    until: str
    """Wall-clock time of the lapse, UTC, ISO 8601 (to the second)."""
    on_lapse: OnLapse = "stop"
    ttl_s: NonNegativeFloat = 0.0


class LeaseState(msgspec.Struct, frozen=True, tag="lease", tag_field="type", forbid_unknown_fields=True):
    """The lease after the request; None: nobody holds it."""

    lease: Lease | None = None


LeaseEventKind = Literal["acquired", "taken", "returned", "lapsed"]


class LeaseEvent(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """On `lease/event`: `taken` tells the displaced holder (`holder`) who took it (`by`)."""

    kind: LeaseEventKind
    holder: str
    by: str = ""
    reason: str = ""
    lease: Lease | None = None
    """The lease after the event (None once returned or lapsed)."""
