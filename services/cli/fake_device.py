"""`lejon fake-device`: serve a fake device with a simulated robot behind it, to try the whole
hardware path without the hardware. `lejon fake-device buildhat` prints its pty's path, for
`lejon run --hardware buildhat --device PATH` and `lejon hardware check`; it serves until SIGINT
or SIGTERM (exit 0). Each kind of device is a sub-command."""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("fake-device", help="serve a fake device (a simulated robot behind its protocol)")
    kinds = p.add_subparsers(dest="kind", required=True, metavar="KIND")
    hat = kinds.add_parser(
        "buildhat", help="a fake Raspberry Pi Build HAT on a pty, two motors on the profile's ports"
    )
    hat.add_argument("--profile", default="spike", metavar="NAME|PATH")
    hat.add_argument("--seed", type=int, default=0, metavar="S")
    hat.add_argument("--no-noise", action="store_true", help="an ideal simulated robot")
    hat.add_argument("--latency-ms", type=float, default=1.0, metavar="MS", help="the HAT's own delay a line")
    hat.add_argument("--jitter-ms", type=float, default=0.5, metavar="MS", help="uniform jitter a line")
    hat.add_argument(
        "--drop", type=float, default=0.0, metavar="P", help="lose each report line with probability P"
    )
    hat.add_argument(
        "--initial-position", type=int, default=0, metavar="DEG", help="the motors' POS at power-on"
    )
    hat.set_defaults(func=_buildhat)


def _buildhat(args: argparse.Namespace) -> int:
    from services.hardware.buildhat.fake_hat import FakeHat, Link  # the HAT's modules only when asked for

    if not 0.0 <= args.drop <= 1.0:
        raise InvalidInput("drop", f"must be a probability from 0 to 1, got {args.drop}")
    for name in ("latency_ms", "jitter_ms"):
        if getattr(args, name) < 0:
            raise InvalidInput(name.replace("_", "-"), f"must be 0 or more, got {getattr(args, name)}")
    profile = load_profile(args.profile)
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
