"""`lejon hardware check`, and the `--hardware` options of `lejon run`: a real robot.

`lejon hardware check` is the first thing to run when wiring a robot: it finds the brick, prints
its firmware, battery, ports and counts, and with `--spin` turns each wheel's motor a few degrees
forward and says which way its count went, and whether it counted at all (a motor in another
port); which way the wheel turned a person sees (an NXT motor's encoder always counts up when it
is driven forward: a wheel that turned backward is `motors_reversed` and `sensors_count_backward`).
With `--speeds` it measures the robot's own velocity vector (`services/hardware/speeds.py`).
Exit 0 when all is well, 4 when the device cannot be reached or refuses the profile's ports.
"""

from __future__ import annotations

import argparse
import logging
import sys
import time
from typing import TYPE_CHECKING

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import MotorOutput
from services.hardware import speeds
from services.hardware.contract import DeviceError, WheelDevice

if TYPE_CHECKING:
    from services.hardware.buildhat.device import BuildHatDevice
from services.hardware.nxt.bridge import FAKE, nxt_device, time_base_for, with_time_base

HARDWARE = ("nxt", "buildhat")
DEFAULT_PROFILE = {"nxt": "nxt", "buildhat": "spike"}
NO_DEVICE = 4
SPIN_TICKS = 30
"""Degrees each motor turns in `check --spin`: a few, so a robot on the desk barely moves."""


def add_run_arguments(p: argparse.ArgumentParser) -> None:
    """`lejon run --hardware nxt --transport T [--time-base MS]`."""
    group = p.add_argument_group("a real robot (instead of the simulated RCX)")
    group.add_argument("--hardware", choices=HARDWARE, default=None, help="the brick the bridge talks to")
    group.add_argument(
        "--transport",
        default="usb",
        metavar="T",
        help="usb, bluetooth:ADDRESS, socket:HOST:PORT, devfile:PATH, or fake (a fake brick in this "
        "process) (default usb)",
    )
    group.add_argument(
        "--device",
        dest="hat_device",
        default=None,
        metavar="PATH",
        help="buildhat: the HAT's serial port (default /dev/serial0), or fake (a fake HAT in this process)",
    )
    group.add_argument(
        "--time-base",
        type=int,
        default=None,
        metavar="MS",
        help="the bridge's sample period (default: the transport's, docs/guide/hardware.md)",
    )


def robot_profile(args: argparse.Namespace, given: str | None) -> DriveParameters:
    """The profile of a `--hardware` run, on its transport's time base (or `--time-base`)."""
    profile = load_profile(given or DEFAULT_PROFILE[args.hardware])
    if args.hardware == "buildhat":  # the HAT's stream is the same whatever the link: the profile's
        time_base = args.time_base if args.time_base is not None else profile.time_base_ms
    else:
        time_base = args.time_base if args.time_base is not None else time_base_for(args.transport)
    if time_base < 10:
        raise InvalidInput("time-base", f"must be at least 10 ms, got {time_base}")
    return with_time_base(profile, time_base)


def device_factory(args: argparse.Namespace) -> tuple[object, str]:
    """(a RobotOptions.device factory, the transport) for `lejon run --hardware`."""
    if args.hardware == "buildhat":
        from services.hardware.buildhat.device import DEFAULT_DEVICE

        path = args.hat_device or DEFAULT_DEVICE

        def hat(profile: DriveParameters, seed: int) -> WheelDevice:
            return make_device(profile, path, seed=seed)

        return hat, f"serial {path}"
    transport = args.transport
    logging.getLogger("nxt.backend").setLevel(logging.CRITICAL)  # a brick not found: our message says it
    if transport != FAKE:
        from services.hardware.nxt.device import Transport

        Transport.parse(transport)  # refuse a bad one before joining the bus

    def make(profile: DriveParameters, seed: int) -> WheelDevice:
        return nxt_device(transport, profile, seed)

    return make, transport


def register(sub: argparse._SubParsersAction[argparse.ArgumentParser]) -> None:
    p = sub.add_parser("hardware", help="a real robot: check the brick and its wiring")
    inner = p.add_subparsers(dest="hardware_command", required=True, metavar="SUBCOMMAND")
    check = inner.add_parser(
        "check", help="find the brick; firmware, battery, ports, counts; spin the motors"
    )
    check.add_argument("--hardware", choices=HARDWARE, default="nxt")
    check.add_argument("--transport", default="usb", metavar="T", help="nxt: as for lejon run (default usb)")
    check.add_argument(
        "--device",
        dest="hat_device",
        default=None,
        metavar="PATH",
        help="buildhat: as for lejon run (default /dev/serial0)",
    )
    check.add_argument(
        "--profile", default=None, metavar="NAME|PATH", help="its [ports] (default: nxt; buildhat: spike)"
    )
    check.add_argument(
        "--spin", action="store_true", help=f"turn each motor {SPIN_TICKS}° forward and say how it counted"
    )
    check.add_argument(
        "--speeds",
        action="store_true",
        help="measure each level's speed, the robot turning in place, and print its velocity_vector",
    )
    check.set_defaults(func=_check)


def _check(args: argparse.Namespace) -> int:
    profile = load_profile(args.profile or DEFAULT_PROFILE[args.hardware])
    try:
        if args.hardware == "buildhat":
            return _check_buildhat(args, profile)
        return _check_nxt(args, profile)
    except DeviceError as error:
        print(f"lejon: {error}", file=sys.stderr)
        return NO_DEVICE
    except InvalidInput as error:
        print(f"lejon: the profile does not fit the device: {error.field}: {error.rule}", file=sys.stderr)
        return NO_DEVICE


def _check_nxt(args: argparse.Namespace, profile: DriveParameters) -> int:
    device = device_factory(args)[0]
    assert callable(device)
    wheels: WheelDevice = device(profile, 0)
    try:
        info = wheels.open(profile.ports)
        ports = profile.ports
        print(f"{info.kind} {info.name}, firmware {info.firmware}, over {info.transport}")
        print(
            f"battery: {info.battery_mv / 1000:.2f} V" if info.battery_mv is not None else "battery: unknown"
        )
        print(f"ports: left motor {ports.motor_left}, right motor {ports.motor_right} (the device has "
              f"{', '.join(info.motor_ports)}); counters wrap at {info.counter_max}")  # fmt: skip
        reading = wheels.read()
        print(f"counts: left {reading.left}, right {reading.right}")
        if args.spin:
            for side in ("left", "right"):
                _spin(wheels, profile, side)
        if args.speeds:
            speeds.report(wheels, profile)
    finally:
        wheels.close()
    return 0


def _spin(wheels: WheelDevice, profile: DriveParameters, side: str) -> None:
    """One motor forward at a middle level for SPIN_TICKS (the device stops it), the other braked."""
    before = wheels.read()
    drive = MotorOutput("forward", (profile.power_min + profile.power_max + 1) // 2)
    stop = MotorOutput("stop")
    outputs = (drive, stop) if side == "left" else (stop, drive)
    wheels.apply(*outputs, WheelPair(SPIN_TICKS, SPIN_TICKS), before)
    time.sleep(0.6)
    wheels.apply(stop, stop, WheelPair(0, 0), before)
    time.sleep(0.2)
    after = wheels.read()
    counted = (after.left - before.left) if side == "left" else (after.right - before.right)
    if counted == 0:
        verdict = "did not count: is its motor plugged into that port?"
    elif counted > 0:
        verdict = "its encoder counts with it; the wheel should have turned forward, else set motors_reversed"
    else:
        verdict = "it counted backward: its encoder and its motor disagree (a motor's own encoder never does)"
    port = profile.ports.motor_left if side == "left" else profile.ports.motor_right
    direction = "up" if counted > 0 else "down" if counted < 0 else "none"
    print(f"{side} motor ({port}) forward: counted {counted:+d} ({direction}), {verdict}")


def _check_buildhat(args: argparse.Namespace, profile: DriveParameters) -> int:
    """The HAT's own check (services/hardware/buildhat/check.py): its pulse is renewed while a
    wheel spins, and it says which way each wheel counted against the profile."""
    from services.hardware.buildhat.check import check

    ok = check(make_device(profile, args.hat_device), profile, args.spin, speeds=args.speeds)
    return 0 if ok else 1


def make_device(profile: DriveParameters, device: str | None = None, *, seed: int = 0) -> BuildHatDevice:
    """The HAT on `device` (default /dev/serial0), or `fake`: a fake HAT served in this process on
    a pty (the whole hardware path without a HAT: `lejon run --hardware buildhat --device fake`)."""
    if device == "fake":
        from services.hardware.buildhat.fake_device import FakeBuildHatDevice

        return FakeBuildHatDevice(profile, seed=seed)
    from services.hardware.buildhat.device import DEFAULT_DEVICE, BuildHatDevice

    return BuildHatDevice(profile, device or DEFAULT_DEVICE)
