"""`lejon fake-device`: a fake device with a simulated robot behind it, to try the whole hardware
path without the hardware. Runs until SIGINT/SIGTERM (exit 0).

- `lejon fake-device nxt`: a fake NXT brick (`lejon run --hardware nxt --transport
  socket:HOST:PORT` or `devfile:PATH` connects to it);
- `lejon fake-device buildhat`: a fake Raspberry Pi Build HAT on a pty, whose path it prints
  first on its own line (`lejon run --hardware buildhat --device PATH`)."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile

DEFAULT_PROFILE = {"nxt": "nxt", "buildhat": "spike"}


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("fake-device", help="serve a fake device with a simulated robot behind it")
    p.add_argument("device", choices=["nxt", "buildhat"])
    p.add_argument(
        "--listen", default="127.0.0.1:2727", metavar="HOST:PORT", help="nxt: the socket backend's address"
    )
    p.add_argument(
        "--devfile", action="store_true", help="nxt: also serve it on a pty (devfile:PATH), printed"
    )
    p.add_argument("--latency", default="usb", metavar="LINK", help="nxt: the link's timing (default usb)")
    p.add_argument(
        "--profile",
        default=None,
        metavar="NAME|PATH",
        help="the robot behind it (default nxt; buildhat: spike)",
    )
    p.add_argument("--seed", type=int, default=0, metavar="S")
    hat = p.add_argument_group("buildhat: the serial link (115200 baud) and the robot")
    hat.add_argument("--no-noise", action="store_true", help="an ideal simulated robot")
    hat.add_argument("--latency-ms", type=float, default=1.0, metavar="MS", help="the HAT's own delay a line")
    hat.add_argument("--jitter-ms", type=float, default=0.5, metavar="MS", help="uniform jitter a line")
    hat.add_argument(
        "--drop", type=float, default=0.0, metavar="P", help="lose each report line with probability P"
    )
    hat.add_argument(
        "--initial-position", type=int, default=0, metavar="DEG", help="the wheels' counts at power-on"
    )
    p.set_defaults(func=_serve)


def _serve(args: argparse.Namespace) -> int:
    return _buildhat(args) if args.device == "buildhat" else _nxt(args)


def _nxt(args: argparse.Namespace) -> int:
    from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick
    from services.hardware.nxt.firmware import Wiring

    if args.latency not in LATENCIES:
        raise InvalidInput("latency", f"must be one of {', '.join(sorted(LATENCIES))}, got {args.latency!r}")
    host, _, port = args.listen.rpartition(":")
    if not host or not port.isdigit() or not 0 <= int(port) < 65536:
        raise InvalidInput("listen", f"must be HOST:PORT, got {args.listen!r}")
    robot = load_profile(args.profile or DEFAULT_PROFILE["nxt"])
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


def _buildhat(args: argparse.Namespace) -> int:
    from services.hardware.buildhat.fake_hat import FakeHat, Link  # the HAT's modules only when asked for

    if not 0.0 <= args.drop <= 1.0:
        raise InvalidInput("drop", f"must be a probability from 0 to 1, got {args.drop}")
    for name in ("latency_ms", "jitter_ms"):
        if getattr(args, name) < 0:
            raise InvalidInput(name.replace("_", "-"), f"must be 0 or more, got {getattr(args, name)}")
    profile = load_profile(args.profile or DEFAULT_PROFILE["buildhat"])
    link = Link(latency_ms=args.latency_ms, jitter_ms=args.jitter_ms, drop=args.drop, seed=args.seed)
    done = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: done.set())
    with FakeHat(
        profile, link=link, seed=args.seed, noise=not args.no_noise, initial_position=args.initial_position
    ) as fake:
        print(fake.path, flush=True)
        print(
            f"lejon: a fake Build HAT ({profile.name}, motors on {profile.ports.motor_left} and "
            f"{profile.ports.motor_right}) on {fake.path}: "
            f"lejon run --hardware buildhat --device {fake.path}",
            file=sys.stderr,
            flush=True,
        )
        done.wait()
    return 0
