"""Distance the robot travels after a `kill -9` of the steerer at full speed.

Realtime, DIDI, the services as processes: `lejon run --services drive-model,rcx-sim` and
`lejon run --services steerer`. Each run drives a short first figure (the robot seen to drive),
then a long TRANSLATE at power 7, kills the steerer with SIGKILL once the robot has
driven a full time base (4.9 cm; a run that never does is retried and counted), and measures
on `rcx/truth` the distance from the last true pose before the kill to where the robot stands
still. The drive-model sees the steerer's liveliness token go and tells the RCX to brake
(services/drive_model/loss.py); the RCX's deadman would brake only a time base later
(`DEADMAN_TIME_BASES`).

    .venv/bin/python benchmarks/stop_on_loss.py [--runs 5]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics

from processes import lejon_run

from lejon_bus.bridge import Bus, Subscription
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.drive import PathStatus, StatusReply, StatusRequest, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import TruthPose
from services.drive_model.loss import loss_bound_cm


class NeverStarted(RuntimeError):
    """The figure never reached full speed (seen on a loaded machine: a steerer late by a time
    base is braked by the RCX's deadman)."""


async def full_speed(truth: Subscription[TruthPose], limit: int = 200) -> TruthPose:
    """The first true pose a full time base's travel (DIDI: 6 ticks, 4.95 cm) after the one before."""
    before = await truth.get(10.0)
    for _ in range(limit):
        now = await truth.get(5.0)
        step = math.hypot(now.pose.x_cm - before.pose.x_cm, now.pose.y_cm - before.pose.y_cm)
        if now.seq == before.seq + 1 and step > 4.5:
            return now
        before = now
    raise NeverStarted


async def status(bus: Bus, keys: Keys, command_id: str) -> str:
    reply = await bus.query(keys.status, StatusRequest(command_id), StatusReply, timeout=5.0)
    return reply.status if isinstance(reply, PathStatus) else "refused"


async def one_run(run: int) -> float:
    endpoint, robot = free_endpoint(), f"loss{run}"
    keys = Keys(robot)
    common = ("--robot", robot, "--mode", "realtime", "--seed", str(run))
    procs = [lejon_run("--services", "drive-model,rcx-sim", "--listen", endpoint, *common)]
    try:
        bus = await Bus.open(BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "-1"}))
        try:
            truth = bus.subscribe(keys.truth, TruthPose)
            alive = bus.watch_alive(keys.alive("steerer"))
            steerer = lejon_run("--services", "steerer", "--connect", endpoint, *common)
            procs.append(steerer)
            await alive.get(30.0)
            # a short first figure: each run then starts from a robot seen to drive
            await bus.query(keys.submit, SubmitPath([Translate(5.0)], "warm-up"), SubmitReply, timeout=5.0)
            async with asyncio.timeout(20.0):
                while await status(bus, keys, "warm-up") != "ended":
                    await asyncio.sleep(0.1)
            long = SubmitPath([Translate(2000.0, power=7)], "long")
            await bus.query(keys.submit, long, SubmitReply, timeout=5.0)
            last = await full_speed(truth)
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
    with open("/proc/loadavg") as load:
        print(f"load {load.read().split()[:3]}")
    distances: list[float] = []
    failed = 0
    for i in range(args.runs * 3):  # bounded: runs whose robot never started are retried
        if len(distances) == args.runs:
            break
        try:
            distances.append(await one_run(i))
        except NeverStarted:
            failed += 1
    bound = loss_bound_cm(load_profile("didi"))
    print(f"distance after kill -9 of the steerer at full speed, DIDI, {args.runs} runs:")
    print("  " + ", ".join(f"{d:.1f}" for d in distances) + " cm")
    print(f"  median {statistics.median(distances):.1f} cm, max {max(distances):.1f} cm")
    print(f"  (target <= 10 cm; the pose's uncertainty bound: {bound:.1f} cm)")
    print(f"  ({failed} runs whose robot never started were retried)")


if __name__ == "__main__":
    asyncio.run(main())
