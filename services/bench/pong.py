"""The far end of `lejon bench lockstep`'s cross-process floors: a bare zenoh-python echo.

    python -m services.bench.pong --connect tcp/127.0.0.1:PORT [--zenoh-mode client]

It answers every sample on `bench/floor/ping` with the same bytes on `bench/floor/pong`, handing
each through its asyncio loop first (zenoh thread → `call_soon_threadsafe` → put), as a service
of ours answers a message. With the benchmark's own loop that makes two thread → loop
hand-overs and two TCP hops per round trip: a lockstep time base across processes without our
code. Runs until SIGTERM or SIGINT.
"""

from __future__ import annotations

import argparse
import asyncio
import dataclasses
import signal

import zenoh

from lejon_bus.session import BusOptions, open_session
from services.cli.common import add_bus_arguments, bus_options

PING = "bench/floor/ping"
PONG = "bench/floor/pong"


async def serve(options: BusOptions) -> None:
    loop = asyncio.get_running_loop()
    stop = asyncio.Event()
    for signum in (signal.SIGTERM, signal.SIGINT):
        loop.add_signal_handler(signum, stop.set)
    session = await asyncio.to_thread(open_session, options)
    try:
        pong = session.declare_publisher(PONG, congestion_control=zenoh.CongestionControl.BLOCK)
        subscriber = session.declare_subscriber(
            PING, lambda sample: loop.call_soon_threadsafe(pong.put, sample.payload.to_bytes())
        )
        await stop.wait()
        subscriber.undeclare()  # type: ignore[no-untyped-call]
    finally:
        await asyncio.to_thread(session.close)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(prog="python -m services.bench.pong", description=__doc__)
    add_bus_arguments(parser, "client")
    options = bus_options(parser.parse_args(argv), "client")
    # the benchmark starts this before its own end listens: keep trying instead of failing at once
    asyncio.run(serve(dataclasses.replace(options, extra={"connect/timeout_ms": "-1"})))


if __name__ == "__main__":
    main()
