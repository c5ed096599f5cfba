"""Stop distance of a SPIKE driving base on the Build HAT at full speed when its host goes away.

The fake HAT runs in this process (its firmware keeps a motor's last setpoint without a host, as
the real one does); the bridge's device runs in a child process through the real `buildhat`
library on the fake's pty, renewing full power every time base as the bridge's clock does. Once
the robot is at full speed:

- `bridge-killed`: SIGKILL of the child (the bridge process dies: nobody renews anything);
- `link-gone`: the link goes silent (nothing crosses either way; the child's brake never arrives);
- `bridge-killed-no-pulse`: as the first, with plain `set <duty>` instead of the HAT-side pulse:
  what the HAT does without the bridge's stop (it drives on; measured for 3 s);
- `steerer-killed`: `lejon run --hardware buildhat` (the bridge) and `lejon run --services
  drive-model,steerer` as processes, a TRANSLATE of 400 cm at full power, then SIGKILL of the
  second: the bridge's deadman brakes (and the pulse ends anyway).

The distance is the true pose's travel from the moment of the event to standstill.

    .venv/bin/python benchmarks/buildhat_stops.py [--runs 3] [--scenarios steerer-killed,...]
"""

from __future__ import annotations

import argparse
import math
import os
import signal
import socket
import statistics
import subprocess
import sys
import time
from pathlib import Path

from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.rcx import MotorOutput
from services.hardware.buildhat.device import BuildHatDevice
from services.hardware.buildhat.fake_hat import FakeHat
from services.hardware.contract import DeviceError

ROOT = Path(__file__).resolve().parents[1]
PROFILE = load_profile("spike")
FULL = MotorOutput("forward", PROFILE.power_max)


def child(path: str, pulse_s: float | None) -> None:
    """The bridge's device at full power, renewed every time base, until killed."""
    device = BuildHatDevice(PROFILE, path, pulse_s=pulse_s)
    device.open(PROFILE.ports)
    print("ready", flush=True)
    far = WheelPair(10**6, 10**6)
    time_base_s = PROFILE.time_base_ms / 1000.0
    deadline = time.monotonic()
    while True:
        deadline += time_base_s
        try:
            device.apply(FULL, FULL, far, device.latest())
        except DeviceError:  # the stream went silent: brake (into the void when the link is gone)
            device.brake()
        time.sleep(max(0.0, deadline - time.monotonic()))


def travel(fake: FakeHat, since_x: float, since_y: float) -> float:
    pose = fake.truth().pose
    return math.hypot(pose.x_cm - since_x, pose.y_cm - since_y)


def one_run(scenario: str, seed: int) -> tuple[float, float]:
    """(speed at the event cm/s, distance travelled after it cm)."""
    pulse = "0" if scenario.endswith("no-pulse") else ""
    with FakeHat(PROFILE, seed=seed) as fake:
        proc = subprocess.Popen(
            [sys.executable, __file__, "--child", fake.path, "--pulse", pulse],
            cwd=ROOT,
            stdout=subprocess.PIPE,
            text=True,
        )
        try:
            assert proc.stdout is not None
            assert proc.stdout.readline().strip() == "ready"
            time.sleep(1.5)  # at full speed by now
            a = fake.truth()
            time.sleep(0.2)
            b = fake.truth()
            speed = math.hypot(b.pose.x_cm - a.pose.x_cm, b.pose.y_cm - a.pose.y_cm) / (
                (b.time_ms - a.time_ms) / 1000
            )
            if scenario == "link-gone":
                fake.go_silent()
            else:
                os.kill(proc.pid, signal.SIGKILL)
            start = fake.truth().pose
            limit = time.monotonic() + 3.0
            last = -1.0
            while time.monotonic() < limit:
                time.sleep(0.2)
                moved = travel(fake, start.x_cm, start.y_cm)
                if moved - last < 0.01:
                    break
                last = moved
            return speed, travel(fake, start.x_cm, start.y_cm)
        finally:
            if proc.poll() is None:
                proc.send_signal(signal.SIGKILL)
            proc.wait()


LEJON = [sys.executable, "-m", "services.cli.main"]


def steerer_killed(seed: int, state: Path) -> tuple[float, float]:
    """(speed at the kill cm/s, distance after it cm): the navigator's processes on the fake HAT."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        zenoh = f"tcp/127.0.0.1:{s.getsockname()[1]}"
    common = ["--robot", "stop", "--state-dir", str(state), "--log-level", "ERROR"]
    with FakeHat(PROFILE, seed=seed) as fake:
        hat = ["--hardware", "buildhat", "--device", fake.path]
        bridge = subprocess.Popen([*LEJON, "run", "--services", "rcx-sim", *hat, "--listen", zenoh, *common],
                                  cwd=ROOT)  # fmt: skip
        above = subprocess.Popen([*LEJON, "run", "--services", "drive-model,steerer", "--profile", "spike",
                                  "--connect", zenoh, *common], cwd=ROOT)  # fmt: skip
        try:
            for _ in range(60):  # until the drive-model answers and the bridge holds its token
                done = subprocess.run([*LEJON, "state", "--robot", "stop", "--connect", zenoh],
                                      capture_output=True, text=True, cwd=ROOT)  # fmt: skip
                if done.returncode == 0 and "rcx alive" in done.stdout:
                    break
                time.sleep(0.5)
            warm = [*LEJON, "send", "rotate", "10", "--wait", "--robot", "stop", "--connect", zenoh]
            for _ in range(2):  # the steerer's first figure compiles its controller's step
                subprocess.run(warm, stdout=subprocess.DEVNULL, timeout=60, cwd=ROOT)
            send = [
                *LEJON,
                "send",
                "translate",
                "400",
                "--power",
                "100",
                "--robot",
                "stop",
                "--connect",
                zenoh,
            ]
            sender = subprocess.Popen(send, stdout=subprocess.DEVNULL, cwd=ROOT)
            a = fake.truth()
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline:  # until at full speed: 35 cm/s or more
                time.sleep(0.2)
                b = fake.truth()
                if math.hypot(b.pose.x_cm - a.pose.x_cm, b.pose.y_cm - a.pose.y_cm) > 7.0:
                    break
                a = b
            speed = math.hypot(b.pose.x_cm - a.pose.x_cm, b.pose.y_cm - a.pose.y_cm) / 0.2
            above.send_signal(signal.SIGKILL)
            start = fake.truth().pose
            last = -1.0
            for _ in range(15):
                time.sleep(0.2)
                moved = travel(fake, start.x_cm, start.y_cm)
                if moved - last < 0.01:
                    break
                last = moved
            sender.kill()
            return speed, travel(fake, start.x_cm, start.y_cm)
        finally:
            for proc in (bridge, above):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGKILL)
                proc.wait(timeout=5)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument(
        "--scenarios", default="bridge-killed,link-gone,steerer-killed,bridge-killed-no-pulse"
    )
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--pulse", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, float(args.pulse) if args.pulse else None)
        return
    print(f"load {Path('/proc/loadavg').read_text().split()[:3]}")
    parser_scenarios = args.scenarios.split(",")
    for scenario in parser_scenarios:
        count = args.runs if "no-pulse" not in scenario else 1
        if scenario == "steerer-killed":
            state = Path(f"/tmp/buildhat-stops-{os.getpid()}")
            runs = [steerer_killed(seed, state) for seed in range(count)]
        else:
            runs = [one_run(scenario, seed) for seed in range(count)]
        speeds = [s for s, _ in runs]
        distances = [d for _, d in runs]
        print(
            f"{scenario:24s} speed {statistics.mean(speeds):5.1f} cm/s  stop distance "
            f"median {statistics.median(distances):5.2f} cm, max {max(distances):5.2f} cm "
            f"({', '.join(f'{d:.2f}' for d in distances)})"
            + ("  [still moving after 3 s: no stop]" if "no-pulse" in scenario else "")
        )


if __name__ == "__main__":
    main()
