"""Bus options (command line or code) → a zenoh Config → an open zenoh Session.

Usage::

    options = BusOptions.for_client(connect=["tcp/127.0.0.1:7447"])
    session = open_session(options)                # zenoh.Session (blocking; close it!)

    BusOptions.for_daemon(listen=["tcp/127.0.0.1:0"])   # in code, e.g. tests

Defaults, so that `lejon run` in one terminal and `lejon send translate 100` in another just work:
- daemon: a peer listening on tcp/127.0.0.1:7447 (DEFAULT_ENDPOINT); with `--connect` and no
  `--listen` it listens on tcp/127.0.0.1:0 instead, so that peers started separately can still mesh.
- client (the CLI and the client library): mode client, connecting to tcp/127.0.0.1:7447; opening
  fails at once (zenoh.ZError) when nothing listens there.
Multicast scouting is always off unless a `--zenoh-config` file turns it on. With a config file,
the file is the base and only the options given explicitly override it.

zenoh's low-latency unicast transport is not offered: it has no fragmentation (a SubmitPath of
~1000 figures cannot be sent) and a three-process lockstep on it hung in 1 of 6 runs here
(docs/tools/bench.md); a `--zenoh-config` file can still turn it on, at the user's risk.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import zenoh

from lejon_bus.errors import InvalidInput

DEFAULT_ENDPOINT = "tcp/127.0.0.1:7447"
Mode = Literal["peer", "client", "router"]
BusRole = Literal["daemon", "client"]
MODES: tuple[Mode, ...] = ("peer", "client", "router")


@dataclass(frozen=True)
class BusOptions:
    """Where and how to join the bus; empty lists mean "the role's default"."""

    role: BusRole = "client"
    mode: Mode | None = None
    connect: tuple[str, ...] = ()
    listen: tuple[str, ...] = ()
    config_file: Path | None = None
    extra: dict[str, str] = field(default_factory=dict)
    """Further zenoh config keys → json5 values, e.g. {"transport/link/tx/lease": "2000"}."""

    @classmethod
    def for_daemon(cls, **kwargs: object) -> BusOptions:
        return cls(role="daemon", **kwargs)  # type: ignore[arg-type]

    @classmethod
    def for_client(cls, **kwargs: object) -> BusOptions:
        return cls(role="client", **kwargs)  # type: ignore[arg-type]

    def resolved(self) -> tuple[Mode, list[str], list[str]]:
        """(mode, connect, listen) after the role's defaults; a config file keeps its own."""
        file_based = self.config_file is not None
        mode: Mode = self.mode or ("peer" if self.role == "daemon" else "client")
        connect = list(self.connect)
        listen = list(self.listen)
        if not file_based:
            if self.role == "daemon" and not listen:
                listen = ["tcp/127.0.0.1:0"] if connect else [DEFAULT_ENDPOINT]
            if self.role == "client" and not connect and mode != "router":
                connect = [DEFAULT_ENDPOINT]
        return mode, connect, listen

    def to_args(self) -> list[str]:
        """The same options as command-line arguments (to start a `lejon run` subprocess)."""
        out: list[str] = []
        if self.mode:
            out += ["--zenoh-mode", self.mode]
        for endpoint in self.connect:
            out += ["--connect", endpoint]
        for endpoint in self.listen:
            out += ["--listen", endpoint]
        if self.config_file:
            out += ["--zenoh-config", str(self.config_file)]
        return out


def make_config(options: BusOptions) -> zenoh.Config:
    """The zenoh Config of these options; a bad file or value is InvalidInput naming the option."""
    if options.config_file is not None:
        try:
            config = zenoh.Config.from_file(str(options.config_file))
        except (zenoh.ZError, OSError, ValueError) as error:
            raise InvalidInput("zenoh-config", f"cannot be read as a zenoh json5 config ({error})") from error
    else:
        config = zenoh.Config()
        config.insert_json5("scouting/multicast/enabled", "false")
    mode, connect, listen = options.resolved()
    settings: dict[str, tuple[str, str]] = {}
    if options.mode or options.config_file is None:
        settings["mode"] = ("zenoh-mode", json.dumps(mode))
    if connect:
        settings["connect/endpoints"] = ("connect", json.dumps(connect))
    if listen:
        settings["listen/endpoints"] = ("listen", json.dumps(listen))
    for key, value in options.extra.items():
        settings[key] = (key, value)
    for key, (option, value) in settings.items():
        try:
            config.insert_json5(key, value)
        except (zenoh.ZError, ValueError) as error:
            raise InvalidInput(option, f"is not a valid zenoh setting ({error})") from error
    return config


def open_session(options: BusOptions) -> zenoh.Session:
    """Open a session (blocking, a few ms); raises zenoh.ZError when no endpoint is reachable."""
    return zenoh.open(make_config(options))
