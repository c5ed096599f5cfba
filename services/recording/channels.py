"""What a recording holds per bus key: its MCAP channel (the key as topic), its JSON Schema and the
sample's own time. Pure: no bus, no clock, no file.

Each key of `lejon/<robot>/**` is one channel whose topic is the key itself, with message encoding
`json` and the schema `lejon schema` exports (`schemas/json/<stem>.schema.json`, encoding
`jsonschema`), so any MCAP tool (Foxglove, `mcap cat`) decodes it without lejON.
"""

from __future__ import annotations

import functools
import json

import msgspec

from lejon_bus.keys import spec_of
from schemas.export import render

PROFILE = "lejon"
"""The MCAP header's profile: JSON messages on lejON's keys."""
SCHEMA_ENCODING = "jsonschema"
MESSAGE_ENCODING = "json"
NS_PER_MS = 1_000_000


class _Timed(msgspec.Struct):
    """The one field a message may carry its own time in (rcx/sensors, rcx/truth: `time_ms`)."""

    time_ms: float | None = None


_timed = msgspec.json.Decoder(_Timed)


@functools.cache
def schema_of(stem: str) -> bytes:
    """The JSON Schema of a message stem, exactly as `lejon schema` writes it."""
    return render()[f"{stem}.schema.json"].encode()


@functools.cache
def stem_of(key: str) -> str:
    """The schema stem of a concrete key ("" for a key outside lejON's key space: no schema)."""
    spec = spec_of(key)
    return spec.schema if spec is not None else ""


def robot_of(key: str) -> str:
    """`lejon/<robot>/...` → robot."""
    parts = key.split("/")
    return parts[1] if len(parts) > 2 else ""


def own_time_ns(payload: bytes) -> int | None:
    """The sample's own time (the RCX's `time_ms` since power-on) in ns, None where it has none."""
    if b'"time_ms"' not in payload:
        return None
    try:
        value = _timed.decode(payload).time_ms
    except msgspec.DecodeError:
        return None
    return None if value is None or value < 0 else round(value * NS_PER_MS)


def rename(key: str, robot: str) -> str:
    """The same key under another robot's name (`lejon/a/rcx/sensors` → `lejon/b/rcx/sensors`)."""
    parts = key.split("/")
    if len(parts) < 3:
        raise ValueError(f"not a robot's key: {key}")
    return "/".join([parts[0], robot, *parts[2:]])


def schema_json(stem: str) -> dict[str, object]:
    out: dict[str, object] = json.loads(schema_of(stem))
    return out
