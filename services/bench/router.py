"""A bare zenoh router for the benchmarks' `router` topology: `python -m services.bench.router EP`.

It joins no service and serves no key: it only routes, as the router of a fleet across machines
does. It runs until SIGTERM or SIGINT.
"""

from __future__ import annotations

import signal
import sys
import threading

from lejon_bus.session import BusOptions, open_session


def main(endpoint: str) -> None:
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    session = open_session(BusOptions.for_daemon(mode="router", listen=(endpoint,)))
    try:
        stop.wait()
    finally:
        session.close()  # type: ignore[no-untyped-call]


if __name__ == "__main__":
    main(sys.argv[1])
