"""lejON on a bus: the library (key layout, codec, bus bridge, client, shared maths, profiles).

The public API a client author needs, importable from here: the client (`LejonClient`, its
handles and errors), the bus (`Bus`, its subscriptions and errors), where to join it
(`BusOptions`), the key space (`Keys`), refused input (`InvalidInput`) and the robot profiles.
The names load their module on first use (PEP 562), so `import lejon_bus.kinematics` in a
simulator core does not load zenoh, and `import lejon_bus` alone loads nothing.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from lejon_bus.bridge import Bus, BusError, ErrorReply, NoReply, PresenceChange, Raw, Subscription
    from lejon_bus.client import (
        DEFAULT_TIMEOUT_S,
        Activity,
        ClientError,
        EventsLost,
        LejonClient,
        LoginRefused,
        NoDaemon,
        PathHandle,
        Refused,
    )
    from lejon_bus.errors import InvalidInput
    from lejon_bus.keys import Delivery, Keys
    from lejon_bus.net import free_endpoint
    from lejon_bus.profile import load_profile, parse_profile, shipped_profiles
    from lejon_bus.session import DEFAULT_ENDPOINT, BusOptions

_HOMES = {
    "Bus": "bridge",
    "BusError": "bridge",
    "ErrorReply": "bridge",
    "NoReply": "bridge",
    "PresenceChange": "bridge",
    "Raw": "bridge",
    "Subscription": "bridge",
    "DEFAULT_TIMEOUT_S": "client",
    "Activity": "client",
    "ClientError": "client",
    "EventsLost": "client",
    "LejonClient": "client",
    "LoginRefused": "client",
    "NoDaemon": "client",
    "PathHandle": "client",
    "Refused": "client",
    "InvalidInput": "errors",
    "Delivery": "keys",
    "Keys": "keys",
    "free_endpoint": "net",
    "load_profile": "profile",
    "parse_profile": "profile",
    "shipped_profiles": "profile",
    "DEFAULT_ENDPOINT": "session",
    "BusOptions": "session",
}
"""Each public name → the module of lejon_bus that defines it."""

__all__ = [
    "DEFAULT_ENDPOINT",
    "DEFAULT_TIMEOUT_S",
    "Activity",
    "Bus",
    "BusError",
    "BusOptions",
    "ClientError",
    "Delivery",
    "ErrorReply",
    "EventsLost",
    "InvalidInput",
    "Keys",
    "LejonClient",
    "LoginRefused",
    "NoDaemon",
    "NoReply",
    "PathHandle",
    "PresenceChange",
    "Raw",
    "Refused",
    "Subscription",
    "free_endpoint",
    "load_profile",
    "parse_profile",
    "shipped_profiles",
]


def __getattr__(name: str) -> Any:
    home = _HOMES.get(name)
    if home is None:
        raise AttributeError(f"module 'lejon_bus' has no attribute {name!r}")
    value = getattr(importlib.import_module(f"lejon_bus.{home}"), name)
    globals()[name] = value  # once: the next access is a plain attribute
    return value


def __dir__() -> list[str]:
    return sorted({*globals(), *__all__})
