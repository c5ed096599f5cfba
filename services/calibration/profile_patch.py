"""New values into a profile's TOML text, keeping its layout and comments (a fitted profile
stays a file a person reads). Pure: text in, text out; the result is checked by parsing it."""

from __future__ import annotations

import re

from lejon_bus.profile import parse_profile

_SECTION = re.compile(r"^\s*\[(?P<name>[^\]]+)\]")


def _toml_float(value: float) -> str:
    """Five significant digits, always a TOML float (`150.0`, not `150`)."""
    return repr(float(f"{value:.5g}"))


def patch_profile(text: str, section: str | None, values: dict[str, float], source: str = "profile") -> str:
    """`values` set in `[section]` (None: the top-level table); a key not there is added at the
    end of the section. The patched text must still be a valid profile."""
    lines = text.splitlines()
    current: str | None = None
    end = None  # index after the section's last key line
    done: set[str] = set()
    for i, line in enumerate(lines):
        head = _SECTION.match(line)
        if head:
            current = head.group("name").strip()
            continue
        if current != section:
            continue
        key = re.match(
            r"^(?P<lead>\s*)(?P<key>[A-Za-z_][\w-]*)(?P<eq>\s*=\s*)(?P<value>[^#]*?)(?P<rest>\s*#.*)?$", line
        )
        if not key:
            continue
        end = i + 1
        name = key.group("key")
        if name in values:
            new = _toml_float(values[name])
            rest = key.group("rest") or ""
            pad = max(1, len(key.group("value")) + len(rest) - len(rest.lstrip()) - len(new)) if rest else 0
            lines[i] = f"{key.group('lead')}{name}{key.group('eq')}{new}{' ' * pad}{rest.lstrip()}"
            done.add(name)
    missing = [f"{name} = {_toml_float(v)}" for name, v in values.items() if name not in done]
    if missing:
        if end is None:
            if section is None:
                lines[0:0] = missing
            else:
                lines += ["", f"[{section}]", *missing]
        else:
            lines[end:end] = missing
    out = "\n".join(lines) + "\n"
    parse_profile(out, source)
    return out
