"""The key space of one robot: every zenoh key, its message type and its delivery policy.

Usage::

    keys = Keys("didi")            # refuses ids that are not one key chunk (InvalidInput "robot")
    keys.submit                    # "lejon/didi/drive/submit"
    keys.event("finished")         # "lejon/didi/drive/event/finished"
    keys.events                    # "lejon/didi/drive/event/*" (subscribe to every kind)
    keys.alive("steerer")          # "lejon/didi/alive/steerer" (liveliness token)
    spec_of("lejon/didi/rcx/motors")   # KeySpec: message type, role, delivery

Pure (no zenoh): the bridge maps `Delivery` onto zenoh's congestion control and its queues.
"""

from __future__ import annotations

import enum
import re
from dataclasses import dataclass
from typing import Any, Literal

from lejon_bus.errors import InvalidInput
from schemas import clients, drive, estop, rcx, steer

PREFIX = "lejon"
SERVICES = ("drive-model", "steerer", "rcx-sim")
_CHUNK = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")


class Delivery(enum.Enum):
    """What happens when a receiver cannot keep up (the overflow policy of a key)."""

    RELIABLE = "reliable"
    """Never dropped: the publisher uses CongestionControl.BLOCK and a full receiving queue blocks
    zenoh's delivery thread (backpressure). Commands and the RCX clock, between the services
    (under the access control only the robot's identity may subscribe to them)."""
    LATEST = "latest"
    """Telemetry: the publisher uses CongestionControl.DROP and a full receiving queue drops its
    oldest message, so a slow reader always gets the newest ones."""
    FANOUT = "fanout"
    """Events to any number of clients (motion events, RCX events): put off the loop by the
    bus's fan-out thread (a bounded FIFO: beyond it, dropped, counted and logged) with
    CongestionControl.BLOCK, so that a subscriber that stops reading holds up that thread only,
    until zenoh closes its link, never the publisher's loop (a put with BLOCK on the loop held the
    daemon for 5 s). DROP was tried: it dropped events for healthy clients that read a burst
    slower than it was sent. Received as RELIABLE; a client that missed events (its link was
    closed) asks `drive/status`: the outcomes outlive their events."""


Role = Literal["publish", "query", "liveliness"]


@dataclass(frozen=True)
class KeySpec:
    suffix: str
    """After `lejon/<robot>/`; `*` stands for one chunk (the event kind, the service name)."""
    role: Role
    message: Any
    """The type on the wire (a Struct or a tagged union); for queries the request type."""
    reply: Any = None
    """For queries: the reply type."""
    delivery: Delivery = Delivery.RELIABLE
    in_turn: bool = False
    """Published behind the publisher's FANOUT puts still queued (the bus's fan-out thread), so a
    subscriber of it and the events together (`drive/**`) sees publication order."""
    schema: str = ""
    """Stem of the message's file in `schemas/json/` (the reply's for queries: `reply_schema`)."""
    reply_schema: str = ""
    doc: str = ""


KEY_SPECS: tuple[KeySpec, ...] = (
    KeySpec(
        "drive/submit",
        "query",
        drive.SubmitPath,
        drive.SubmitReply,
        schema="submit-path",
        reply_schema="submit-reply",
        doc="client → drive-model: queue a path; Accepted (id, queue position) or Rejected (field, rule)",
    ),
    KeySpec(
        "drive/control",
        "query",
        drive.ControlRequest,
        drive.ControlReply,
        schema="control-request",
        reply_schema="control-reply",
        doc="client → drive-model: pause, resume, cancel (id or all), clear, reset-pose",
    ),
    KeySpec(
        "drive/submit/*",
        "query",
        drive.SubmitPath,
        drive.SubmitReply,
        schema="submit-path",
        reply_schema="submit-reply",
        doc="client → drive-model: queue a path as the client of the last chunk (the ACL: only that user)",
    ),
    KeySpec(
        "drive/control/*",
        "query",
        drive.ControlRequest,
        drive.ControlReply,
        schema="control-request",
        reply_schema="control-reply",
        doc="client → drive-model: control as the client of the last chunk (own paths, or the lease)",
    ),
    KeySpec(
        "lease/request/*",
        "query",
        clients.LeaseRequest,
        drive.LeaseReply,
        schema="lease-request",
        reply_schema="lease-reply",
        doc="client → drive-model: acquire, take, keep-alive, return or status of the robot's lease",
    ),
    KeySpec(
        "lease/event",
        "publish",
        clients.LeaseEvent,
        schema="lease-event",
        doc="drive-model → clients: the lease was acquired, taken (the holder is told), returned, lapsed",
    ),
    KeySpec(
        "estop/endpoint/*",
        "publish",
        estop.EStopCheckIn,
        schema="estop-check-in",
        doc="e-stop endpoint → steerer, rcx, drive-model: check-in within its timeout, press, release",
    ),
    KeySpec(
        "estop/resume",
        "publish",
        estop.EStopResume,
        schema="estop-resume",
        doc="drive-model → steerer, rcx: a client resumed; the stop's latch clears if nobody presses",
    ),
    KeySpec(
        "estop/event/*",
        "publish",
        estop.EStopEvent,
        schema="estop-event",
        doc="steerer, rcx → anyone: the e-stop took effect (stopped), was released or resumed",
    ),
    KeySpec(
        "drive/state",
        "query",
        drive.StateRequest,
        drive.DriveState,
        schema="state-request",
        reply_schema="drive-state",
        doc="client → drive-model, payload optional (a page of the queue): state, current, queue, pose",
    ),
    KeySpec(
        "drive/status",
        "query",
        drive.StatusRequest,
        drive.StatusReply,
        schema="status-request",
        reply_schema="status-reply",
        doc="client → drive-model: queued, running, ended (its terminal events) or unknown",
    ),
    KeySpec(
        "drive/report",
        "publish",
        drive.MotionReport,
        delivery=Delivery.LATEST,
        in_turn=True,
        schema="motion-report",
        doc="drive-model → clients, every time base while a figure runs",
    ),
    KeySpec(
        "drive/event/*",
        "publish",
        drive.MotionEvent,
        delivery=Delivery.FANOUT,
        schema="motion-event",
        doc="drive-model → clients: accepted, started, paused, resumed, finished, cancelled, failed",
    ),
    KeySpec(
        "steer/command",
        "publish",
        steer.SteerCommand,
        schema="steer-command",
        doc="drive-model → steerer: setup, move, pause, cancel",
    ),
    KeySpec(
        "steer/odometry",
        "publish",
        steer.SteerOdometry,
        delivery=Delivery.LATEST,
        schema="steer-odometry",
        doc="steerer → drive-model: odometry after each sample of a running figure",
    ),
    KeySpec(
        "steer/finished",
        "publish",
        steer.SteeringFinished,
        schema="steering-finished",
        doc="steerer → drive-model: target ticks reached, motors stopped",
    ),
    KeySpec(
        "rcx/sensors",
        "publish",
        rcx.SensorSample,
        schema="sensor-sample",
        doc="rcx → steerer: one sample per time base (the clock; lockstep must not lose one)",
    ),
    KeySpec(
        "rcx/motors",
        "publish",
        rcx.MotorCommand,
        schema="motor-command",
        doc="steerer → rcx: the answer to sample `seq`",
    ),
    KeySpec(
        "rcx/truth",
        "publish",
        rcx.TruthPose,
        delivery=Delivery.LATEST,
        schema="truth-pose",
        doc="rcx-sim → anyone: ground-truth pose (simulator only)",
    ),
    KeySpec(
        "rcx/event",
        "publish",
        rcx.RcxEvent,
        delivery=Delivery.FANOUT,
        schema="rcx-event",
        doc="rcx → anyone: started, stopped, deadman, lockstep-timeout",
    ),
    KeySpec(
        "rcx/fault",
        "publish",
        rcx.RcxFault,
        schema="rcx-fault",
        doc="anyone (the robot role) → rcx-sim: fault injection, block / delay / drop (simulator only)",
    ),
    KeySpec(
        "alive/*",
        "liveliness",
        None,
        doc="liveliness token of each running service (drive-model, steerer, rcx-sim)",
    ),
)


def check_robot(robot: str) -> str:
    """A robot id is one key chunk, so that it cannot reach into another robot's keys."""
    if not _CHUNK.match(robot):
        raise InvalidInput("robot", "must be 1-64 characters of A-Z a-z 0-9 _ . - (one key chunk)")
    return robot


_CLIENT = re.compile(r"^[A-Za-z0-9_.-][A-Za-z0-9_.@-]{0,63}$")


def check_client(client: str) -> str:
    """A client identity in a key is one key chunk that does not start with `@` (zenoh's verbatim
    chunks), so that it cannot reach into another client's keys."""
    if not _CLIENT.match(client):
        raise InvalidInput("client", "must be 1-64 characters of A-Z a-z 0-9 _ . - @, not starting with @")
    return client


@dataclass(frozen=True)
class Keys:
    """Every key of one robot."""

    robot: str

    def __post_init__(self) -> None:
        check_robot(self.robot)

    @property
    def root(self) -> str:
        return f"{PREFIX}/{self.robot}"

    def key(self, suffix: str) -> str:
        return f"{self.root}/{suffix}"

    @property
    def all(self) -> str:
        """Every key of this robot (`lejon/<robot>/**`), e.g. to capture or watch everything."""
        return f"{self.root}/**"

    @property
    def submit(self) -> str:
        return self.key("drive/submit")

    @property
    def control(self) -> str:
        return self.key("drive/control")

    def submit_as(self, client: str) -> str:
        """`drive/submit/<client>`: the ACL grants each user only its own chunk."""
        return self.key(f"drive/submit/{check_client(client)}")

    def control_as(self, client: str) -> str:
        return self.key(f"drive/control/{check_client(client)}")

    def lease_as(self, client: str) -> str:
        return self.key(f"lease/request/{check_client(client)}")

    @property
    def lease_event(self) -> str:
        return self.key("lease/event")

    def estop_endpoint(self, client: str) -> str:
        return self.key(f"estop/endpoint/{check_client(client)}")

    @property
    def estop_endpoints(self) -> str:
        return self.key("estop/endpoint/*")

    @property
    def estop_resume(self) -> str:
        return self.key("estop/resume")

    def estop_event(self, service: str) -> str:
        return self.key(f"estop/event/{service}")

    @property
    def estop_events(self) -> str:
        return self.key("estop/event/*")

    @property
    def state(self) -> str:
        return self.key("drive/state")

    @property
    def status(self) -> str:
        return self.key("drive/status")

    @property
    def report(self) -> str:
        return self.key("drive/report")

    def event(self, kind: str) -> str:
        return self.key(f"drive/event/{kind}")

    @property
    def events(self) -> str:
        return self.key("drive/event/*")

    @property
    def steer_command(self) -> str:
        return self.key("steer/command")

    @property
    def steer_odometry(self) -> str:
        return self.key("steer/odometry")

    @property
    def steer_finished(self) -> str:
        return self.key("steer/finished")

    @property
    def sensors(self) -> str:
        return self.key("rcx/sensors")

    @property
    def motors(self) -> str:
        return self.key("rcx/motors")

    @property
    def truth(self) -> str:
        return self.key("rcx/truth")

    @property
    def rcx_event(self) -> str:
        return self.key("rcx/event")

    @property
    def fault(self) -> str:
        return self.key("rcx/fault")

    def alive(self, service: str) -> str:
        return self.key(f"alive/{service}")

    @property
    def alive_all(self) -> str:
        return self.key("alive/*")


def spec_of(key: str) -> KeySpec | None:
    """The spec of a concrete key `lejon/<robot>/...` (None for a key outside the key space)."""
    parts = key.split("/")
    if len(parts) < 3 or parts[0] != PREFIX:
        return None
    suffix = "/".join(parts[2:])
    for spec in KEY_SPECS:
        head, star, _ = spec.suffix.partition("*")
        if star:
            tail = suffix[len(head) :]
            if suffix.startswith(head) and tail and "/" not in tail:
                return spec
        elif suffix == spec.suffix:
            return spec
    return None


def delivery_of(key: str) -> Delivery:
    """The delivery policy of a key; keys outside the key space are treated as reliable."""
    spec = spec_of(key)
    return spec.delivery if spec else Delivery.RELIABLE


def in_turn(key: str) -> bool:
    """The key goes out behind the events still queued (`KeySpec.in_turn`)."""
    spec = spec_of(key)
    return spec.in_turn if spec else False
