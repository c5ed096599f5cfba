"""The e-stop's rules without a bus: pressed or silent endpoints stop, the latch outlives them."""

from __future__ import annotations

from schemas.estop import EStopCheckIn
from services.estop.core import EStopCore


def test_a_press_latches_until_released_and_resumed() -> None:
    core = EStopCore()
    assert not core.check_in(EStopCheckIn("a", 1.0), 0.0) and not core.stopped
    assert core.check_in(EStopCheckIn("a", 1.0, pressed=True), 0.5)
    assert core.stopped and core.stopping == ["a"] and core.reason == "a pressed the e-stop"
    assert not core.resume() and core.stopped  # pressed: a resume changes nothing
    core.check_in(EStopCheckIn("a", 1.0), 0.6)
    assert core.stopped and core.stopping == []  # released, still latched: never by itself
    assert core.resume() and not core.stopped


def test_a_silent_endpoint_stops_after_its_own_timeout_and_comes_back_by_checking_in() -> None:
    core = EStopCore()
    core.check_in(EStopCheckIn("slow", 2.0), 0.0)
    core.check_in(EStopCheckIn("fast", 0.5), 0.0)
    assert core.tick(0.5) == [] and not core.stopped  # at the timeout, not beyond
    assert core.tick(0.51) == ["fast"] and core.stopping == ["fast"]
    assert core.tick(0.6) == []  # once
    assert "fast did not check in within its timeout" in core.reason
    core.check_in(EStopCheckIn("fast", 0.5), 0.7)
    assert core.stopping == [] and core.stopped
    core.check_in(EStopCheckIn("fast", 0.5), 1.9)
    assert core.tick(2.01) == ["slow"] and not core.resume()


def test_leaving_pressed_keeps_the_latch_but_needs_no_release() -> None:
    core = EStopCore()
    core.check_in(EStopCheckIn("term", 1.0), 0.0)
    assert core.check_in(EStopCheckIn("term", 1.0, pressed=True, leave=True), 0.1)
    assert core.endpoints == [] and core.stopping == [] and core.stopped
    assert core.tick(10.0) == []  # gone: it need not check in
    assert core.resume()
    core.check_in(EStopCheckIn("quiet", 1.0), 0.0)
    core.check_in(EStopCheckIn("quiet", 1.0, leave=True), 0.1)  # a clean leave: no stop
    assert not core.stopped


def test_a_resume_overtaking_its_release_applies_when_the_release_comes_soon() -> None:
    core = EStopCore()
    core.check_in(EStopCheckIn("a", 1.0, pressed=True), 0.0)
    assert not core.resume(1.0)  # the release is still on its way
    core.check_in(EStopCheckIn("a", 1.0), 1.5)
    assert not core.stopped
    core.check_in(EStopCheckIn("a", 1.0, pressed=True), 2.0)
    assert not core.resume(2.1)
    core.check_in(EStopCheckIn("a", 1.0), 3.2)  # too late: a resume must follow the release
    assert core.stopped and core.resume(3.3) and not core.stopped
