"""Distance the robot travels after a `kill -9` of the steerer at full speed.

Realtime, DIDI, the services as processes: `lejon run --services drive-model,rcx-sim` and
`lejon run --services steerer`. Each run drives a long TRANSLATE at power 7, kills the steerer
with SIGKILL once the robot is at full speed, and measures on `rcx/truth` the distance from the
last true pose before the kill to where the robot stands still. The drive-model sees the
steerer's liveliness token go and tells the RCX to brake (services/drive_model/loss.py); the
RCX's deadman would brake only a time base later (`DEADMAN_TIME_BASES`).

    .venv/bin/python benchmarks/stop_on_loss.py [--runs 5]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
import subprocess
import sys
from pathlib import Path

from lejon_bus.bridge import Bus
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.drive import MotionReport, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import TruthPose
from services.drive_model.loss import loss_bound_cm

ROOT = Path(__file__).resolve().parents[1]


def lejon_run(*args: str) -> subprocess.Popen[bytes]:
    return subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", "run", *args],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )


async def one_run(run: int) -> float:
    endpoint, robot = free_endpoint(), f"loss{run}"
    keys = Keys(robot)
    common = ("--robot", robot, "--mode", "realtime", "--seed", str(run))
    procs = [lejon_run("--services", "drive-model,rcx-sim", "--listen", endpoint, *common)]
    try:
        bus = await Bus.open(BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"}))
        try:
            truth = bus.subscribe(keys.truth, TruthPose)
            reports = bus.subscribe(keys.report, MotionReport)
            alive = bus.watch_alive(keys.alive("steerer"))
            steerer = lejon_run("--services", "steerer", "--connect", endpoint, *common)
            procs.append(steerer)
            await alive.get(30.0)
            await bus.query(keys.submit, SubmitPath([Translate(2000.0, power=7)]), SubmitReply, timeout=5.0)
            while (await reports.get(10.0)).time_base < 10:  # full speed
                pass
            last = await truth.get(5.0)
            while (newer := truth.get_nowait()) is not None:
                last = newer
            steerer.kill()
            poses = [await truth.get(5.0) for _ in range(3)]
            while not poses[-1].pose == poses[-2].pose == poses[-3].pose:
                poses.append(await truth.get(5.0))
                if len(poses) > 100:
                    raise RuntimeError("the robot did not stop within 10 s")
            end = poses[-1].pose
            return math.hypot(end.x_cm - last.pose.x_cm, end.y_cm - last.pose.y_cm)
        finally:
            await bus.close()
    finally:
        for proc in procs:
            proc.kill()
            proc.wait(5)


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    args = parser.parse_args()
    distances = [await one_run(i) for i in range(args.runs)]
    bound = loss_bound_cm(load_profile("didi"))
    print(f"distance after kill -9 of the steerer at full speed, DIDI, {args.runs} runs:")
    print("  " + ", ".join(f"{d:.1f}" for d in distances) + " cm")
    print(f"  median {statistics.median(distances):.1f} cm, max {max(distances):.1f} cm")
    print(f"  (target <= 10 cm; the pose's uncertainty bound: {bound:.1f} cm)")


if __name__ == "__main__":
    asyncio.run(main())
