"""Stop distance of a SPIKE driving base on the Build HAT at full speed when its host goes away.

The fake HAT runs in this process (its firmware keeps a motor's last setpoint without a host, as
the real one does); the bridge's device runs in a child process through the real `buildhat`
library on the fake's pty, renewing full power every time base as the bridge's clock does. Once
the robot is at full speed:

- `bridge-killed`: SIGKILL of the child (the bridge process dies: nobody renews anything);
- `link-gone`: the link goes silent (nothing crosses either way; the child's brake never arrives);
- `bridge-killed-no-pulse`: as the first, with plain `set <duty>` instead of the HAT-side pulse:
  what the HAT does without the bridge's stop (it drives on; measured for 3 s).

The distance is the true pose's travel from the moment of the event to standstill.

    .venv/bin/python benchmarks/buildhat_stops.py [--runs 3]
"""

from __future__ import annotations

import argparse
import math
import os
import signal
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


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--runs", type=int, default=3)
    parser.add_argument("--child", default=None, help=argparse.SUPPRESS)
    parser.add_argument("--pulse", default="", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        child(args.child, float(args.pulse) if args.pulse else None)
        return
    print(f"load {Path('/proc/loadavg').read_text().split()[:3]}")
    for scenario in ("bridge-killed", "link-gone", "bridge-killed-no-pulse"):
        runs = [one_run(scenario, seed) for seed in range(args.runs if "no-pulse" not in scenario else 1)]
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
