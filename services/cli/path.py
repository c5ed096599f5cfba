"""`lejon path FILE`: queue a path of figures from a JSON or TOML file."""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any

import msgspec

from lejon_bus.errors import InvalidInput
from schemas.drive import SubmitPath
from schemas.figures import Figure
from services.cli.common import Subparsers, client_command
from services.cli.send import add_submit_arguments, submit


def register(sub: Subparsers) -> None:
    p = client_command(sub, "path", "queue a path of figures from a JSON or TOML file", submit)
    p.set_defaults(prepare=lambda args: load_path(args.file))
    p.add_argument("file", type=Path, metavar="FILE", help="JSON list of figures, or TOML [[figures]] tables")
    add_submit_arguments(p)


def load_path(file: Path) -> list[Figure]:
    """A path file: a JSON list of figures, or TOML with a `[[figures]]` array of tables."""
    try:
        text = file.read_text(encoding="utf-8")
    except OSError as error:
        raise InvalidInput("file", f"cannot be read ({error.strerror}: {file})") from error
    if file.suffix == ".toml":
        try:
            raw: Any = tomllib.loads(text).get("figures")
        except tomllib.TOMLDecodeError as error:
            raise InvalidInput("file", f"is not valid TOML ({error})") from error
        if raw is None:
            raise InvalidInput("figures", "missing: a TOML path file is a [[figures]] array of tables")
    else:
        try:
            raw = msgspec.json.decode(text)
        except msgspec.DecodeError as error:
            raise InvalidInput("file", f"is not valid JSON ({error})") from error
    try:  # as a SubmitPath, so that a bad value is named figures[i].field
        return msgspec.convert({"figures": raw}, SubmitPath).figures
    except msgspec.ValidationError as error:
        raise InvalidInput.from_msgspec(error) from error
