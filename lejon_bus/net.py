"""A free port on loopback: for an embedded daemon, a benchmark or a test, which must not meet a
user's daemon on 7447 (DEFAULT_ENDPOINT) nor each other."""

from __future__ import annotations

import socket

LOOPBACK = "127.0.0.1"


def free_port() -> int:
    """A TCP port nothing listens on right now (the OS picks it; free until someone binds it)."""
    with socket.socket() as s:
        s.bind((LOOPBACK, 0))
        return int(s.getsockname()[1])


def free_endpoint() -> str:
    """A zenoh endpoint on loopback at a free port, e.g. `tcp/127.0.0.1:40123`."""
    return f"tcp/{LOOPBACK}:{free_port()}"
