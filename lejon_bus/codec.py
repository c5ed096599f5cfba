"""The wire codec: msgspec JSON, the zenoh encoding `application/json` on every put and reply.

Usage::

    data = encode(MotionEvent(...))                 # bytes, compact JSON
    event = decode(data, MotionEvent)               # or InvalidInput(field, rule)
    reply = decode(data, SubmitReply)               # tagged unions work too

Decoding never lets a msgspec error out: bad JSON is `InvalidInput("message", "is not valid
JSON ...")`, a wrong value names its dotted field (e.g. `figures[0].distance_cm`) and the rule.
`NaN`/`Infinity` are not JSON and are refused as such; `1e999` is "Number out of range" at its
field; Structs built in Python refuse NaN by `require_finite`.
"""

from __future__ import annotations

import functools
import re
from typing import Any, TypeVar, overload

import msgspec

from lejon_bus.errors import InvalidInput

ENCODING = "application/json"
"""The zenoh encoding of every message (zenoh.Encoding.APPLICATION_JSON)."""

T = TypeVar("T")

_encoder = msgspec.json.Encoder()


def encode(message: Any) -> bytes:
    """JSON bytes of a Struct (or of builtins: a list of figures, a dict)."""
    return _encoder.encode(message)


@functools.cache
def _decoder(kind: Any) -> msgspec.json.Decoder[Any]:
    return msgspec.json.Decoder(kind)


_UNKNOWN = re.compile(r"^Object contains unknown field `(?P<name>[^`]+)`$")


def _named(error: InvalidInput) -> InvalidInput:
    """msgspec reports an unknown field at its parent object: name the field itself."""
    match = _UNKNOWN.match(error.rule)
    if not match:
        return error
    parent = "" if error.field in ("message", "") else error.field
    return InvalidInput(".".join(p for p in (parent, match.group("name")) if p), "unknown field")


@overload
def decode(data: bytes | bytearray | memoryview | str, kind: type[T], root: str = "") -> T: ...
@overload
def decode(data: bytes | bytearray | memoryview | str, kind: Any, root: str = "") -> Any: ...
def decode(data: bytes | bytearray | memoryview | str, kind: Any, root: str = "") -> Any:
    """Decode and validate one message; `root` prefixes the field path of an error."""
    if isinstance(data, str):
        data = data.encode()
    try:
        return _decoder(kind).decode(data)
    except msgspec.ValidationError as error:
        raise _named(InvalidInput.from_msgspec(error, root)) from error
    except msgspec.DecodeError as error:
        raise InvalidInput(root or "message", f"is not valid JSON ({error})") from error
