"""The one error type for refused input: it names the field and the rule it broke."""

from __future__ import annotations

import re

import msgspec

_AT = re.compile(r"^(?P<msg>.*?)(?: - at `\$(?P<path>[^`]*)`)?$", re.DOTALL)
_FIELD_FIRST = re.compile(r"^(?P<field>[A-Za-z_][\w.\[\]]*): (?P<rule>.+)$", re.DOTALL)


class InvalidInput(ValueError):
    """Bad input: `field` is a dotted path into the message, `rule` says what was broken."""

    def __init__(self, field: str, rule: str) -> None:
        super().__init__(f"{field}: {rule}")
        self.field = field
        self.rule = rule

    @classmethod
    def from_msgspec(cls, error: msgspec.MsgspecError, root: str = "") -> InvalidInput:
        """Turn msgspec's "<rule> - at `$.a.b`" (or "<field>: <rule> - at ...") into field/rule."""
        match = _AT.match(str(error))
        msg, path = (match.group("msg"), match.group("path") or "") if match else (str(error), "")
        path = path.lstrip(".")
        inner = _FIELD_FIRST.match(msg)
        if inner:
            sub, msg = inner.group("field"), inner.group("rule")
            path = f"{path}.{sub}" if path else sub
        field = ".".join(p for p in (root, path) if p) or "message"
        return cls(field, msg)
