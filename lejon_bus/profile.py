"""Robot profiles: TOML files shipped in `lejon_bus/profiles`, or a user's file by path."""

from __future__ import annotations

import tomllib
from importlib import resources
from pathlib import Path

import msgspec

from lejon_bus.errors import InvalidInput
from schemas.profile import DriveParameters

_SHIPPED = resources.files("lejon_bus") / "profiles"


def shipped_profiles() -> list[str]:
    """Names of the profiles that come with the package."""
    return sorted(p.name.removesuffix(".toml") for p in _SHIPPED.iterdir() if p.name.endswith(".toml"))


def parse_profile(text: str, source: str = "profile") -> DriveParameters:
    """Validate a profile's TOML text; a bad value fails naming the field and the rule."""
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise InvalidInput(source, f"is not valid TOML ({error})") from error
    try:
        return msgspec.convert(raw, DriveParameters)
    except msgspec.ValidationError as error:
        raise InvalidInput.from_msgspec(error) from error


def profile_text(name_or_path: str) -> tuple[str, str]:
    """The TOML text of a shipped profile by name or of a user's file by path, and its source."""
    shipped = _SHIPPED / f"{name_or_path}.toml"
    if "/" not in name_or_path and shipped.is_file():
        return shipped.read_text(encoding="utf-8"), name_or_path
    path = Path(name_or_path)
    if not path.is_file():
        known = ", ".join(shipped_profiles())
        raise InvalidInput("profile", f"no shipped profile or file named {name_or_path!r} (shipped: {known})")
    return path.read_text(encoding="utf-8"), str(path)


def load_profile(name_or_path: str) -> DriveParameters:
    """A shipped profile by name (`didi`, `hilde`, `nxt`) or a user's profile by path."""
    return parse_profile(*profile_text(name_or_path))
