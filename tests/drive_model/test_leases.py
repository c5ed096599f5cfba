"""The lease's rules without a bus or a clock (wall-clock seconds passed in)."""

from __future__ import annotations

import pytest

from lejon_bus.errors import InvalidInput
from schemas.clients import LeaseAcquire, LeaseKeepAlive, LeaseReturn, LeaseTake
from services.drive_model.leases import LeaseBook, utc

T0 = 1_800_000_000.0  # 2027-01-15T08:00:00Z


def test_one_holder_keep_alive_and_lapse() -> None:
    book = LeaseBook()
    assert [e.kind for e in book.request(LeaseAcquire(10.0, "finish"), "alice", "operator", T0)] == [
        "acquired"
    ]
    assert book.held_by_other("alice", T0) is None
    rule = book.held_by_other("bob", T0 + 4.0)
    until = utc(T0 + 10)
    assert (
        rule
        == f"robot leased by alice until {until} (6.0 s more): wait for it, or ask a supervisor to take it"
    )
    with pytest.raises(InvalidInput) as refused:
        book.request(LeaseAcquire(), "bob", "operator", T0 + 1)
    assert refused.value.field == "lease"
    with pytest.raises(InvalidInput, match="bob does not hold the lease \\(alice does\\)"):
        book.request(LeaseKeepAlive(), "bob", "operator", T0 + 1)
    book.request(LeaseKeepAlive(), "alice", "operator", T0 + 9.0)
    assert book.lapse(T0 + 18.9) is None
    lapsed = book.lapse(T0 + 19.0)
    assert lapsed is not None and lapsed.holder == "alice" and lapsed.on_lapse == "finish"
    assert book.lease(T0 + 19.0) is None


def test_take_is_for_supervisors_and_names_who_took_it() -> None:
    book = LeaseBook()
    book.request(LeaseAcquire(), "alice", "operator", T0)
    with pytest.raises(InvalidInput, match="only a supervisor may take the lease; bob's role is operator"):
        book.request(LeaseTake(), "bob", "operator", T0)
    (taken,) = book.request(LeaseTake(5.0), "teacher", "supervisor", T0 + 1)
    assert (taken.kind, taken.holder, taken.by) == ("taken", "alice", "teacher")
    assert taken.lease is not None and taken.lease.holder == "teacher" and taken.lease.until == utc(T0 + 6)
    with pytest.raises(InvalidInput, match="observer and may not hold"):
        book.request(LeaseAcquire(), "guest", "observer", T0)
    (returned,) = book.request(LeaseReturn(), "teacher", "supervisor", T0 + 2)
    assert returned.kind == "returned" and book.lease(T0 + 2) is None
