"""Client tests: real zenoh sessions on loopback, on free ports (never 7447)."""

from __future__ import annotations

import socket

import pytest


def _free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@pytest.fixture
def endpoint() -> str:
    """A loopback endpoint on a port that was free a moment ago."""
    return _free_endpoint()
