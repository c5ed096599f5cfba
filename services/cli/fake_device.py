"""`lejon fake-device nxt`: a fake NXT brick with a simulated robot behind it, to try the whole
hardware path without a brick (`lejon run --hardware nxt --transport socket:HOST:PORT` or
`devfile:PATH` connects to it). Runs until SIGINT/SIGTERM (exit 0)."""

from __future__ import annotations

import argparse
import signal
import threading

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick
from services.hardware.nxt.firmware import Wiring


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("fake-device", help="serve a fake brick with a simulated robot behind it")
    p.add_argument("device", choices=["nxt"])
    p.add_argument(
        "--listen", default="127.0.0.1:2727", metavar="HOST:PORT", help="the socket backend's address"
    )
    p.add_argument("--devfile", action="store_true", help="also serve it on a pty (devfile:PATH), printed")
    p.add_argument(
        "--latency", choices=sorted(LATENCIES), default="usb", help="the link's timing (default usb)"
    )
    p.add_argument("--profile", default="nxt", metavar="NAME|PATH", help="the robot behind the brick")
    p.add_argument("--seed", type=int, default=0, metavar="S")
    p.set_defaults(func=_serve)


def _serve(args: argparse.Namespace) -> int:
    host, _, port = args.listen.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise InvalidInput("listen", f"must be HOST:PORT, got {args.listen!r}")
    robot = load_profile(args.profile)
    wiring = Wiring(robot.ports.motor_left, robot.ports.motor_right)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    with FakeBrick(robot, LATENCIES[args.latency], wiring=wiring, seed=args.seed) as brick:
        bound = brick.serve_socket(host, int(port))
        print(f"fake NXT ({args.latency} latency, robot {robot.name}, motors on {wiring.left} and "
              f"{wiring.right}): --transport socket:{bound[0]}:{bound[1]}", flush=True)  # fmt: skip
        if args.devfile:
            print(f"and --transport devfile:{brick.serve_pty()}", flush=True)
        stop.wait()
    return 0
