"""Distance the robot travels at full speed after it loses its supervisor or its link (DIDI, realtime).

Two losses, each measured on `rcx/truth` from the last true pose before the loss to where the
robot stands (three samples without motion):

- `drive-model`: the services as three `lejon run` processes (the rcx-sim in router mode, the
  steerer and the drive-model its clients); a long TRANSLATE at power 7, the drive-model killed
  with SIGKILL at full speed. The steerer sees the drive-model's liveliness token go and brakes
  (services/steerer/service.py); before, it drove the figure to its end.
- `link`: a `lejon run --services rcx-sim` process and a stand-in steerer session that answers
  each sample with both motors forward at power 7, then stops answering: what the RCX sees when
  its link is cut. Only the RCX's deadman can stop it (services/rcx_sim/service.py,
  DEADMAN_TIME_BASES).

    .venv/bin/python benchmarks/stop_on_supervisor_loss.py [--runs 5] [--loss drive-model|link|both]
"""

from __future__ import annotations

import argparse
import asyncio
import math
import statistics
from pathlib import Path

from processes import lejon_run, listening

from lejon_bus.bridge import Bus, Subscription
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.drive import PathStatus, StatusReply, StatusRequest, SubmitPath, SubmitReply
from schemas.figures import Translate
from schemas.rcx import MotorCommand, MotorOutput, RcxEvent, SensorSample, TruthPose
from services.rcx_sim.service import DEADMAN_TIME_BASES

FULL_SPEED_CM = 4.5
"""A time base at DIDI's top speed: 6 ticks, 4.95 cm."""


class NeverStarted(RuntimeError):
    """The figure ran on the steerer but the robot never moved (seen under load with clients that
    join a router at about the same time: the motor commands did not reach the RCX)."""


async def status(bus: Bus, keys: Keys, command_id: str) -> str:
    reply = await bus.query(keys.status, StatusRequest(command_id), StatusReply, timeout=5.0)
    return reply.status if isinstance(reply, PathStatus) else "refused"


async def full_speed(truth: Subscription[TruthPose], limit: int = 200) -> TruthPose:
    """The first true pose a full time base's travel after the one before."""
    before = await truth.get(10.0)
    for _ in range(limit):
        now = await truth.get(5.0)
        step = math.hypot(now.pose.x_cm - before.pose.x_cm, now.pose.y_cm - before.pose.y_cm)
        if now.seq == before.seq + 1 and step > FULL_SPEED_CM:
            return now
        before = now
    raise NeverStarted("the robot never reached full speed")


async def stand(truth: Subscription[TruthPose], last: TruthPose, limit: int = 100) -> float:
    poses = [await truth.get(5.0) for _ in range(3)]
    while not poses[-1].pose == poses[-2].pose == poses[-3].pose:
        poses.append(await truth.get(5.0))
        if len(poses) > limit:
            raise RuntimeError(f"the robot did not stop within {limit} samples")
    end = poses[-1].pose
    return math.hypot(end.x_cm - last.pose.x_cm, end.y_cm - last.pose.y_cm)


async def drive_model_loss(run: int, state_dir: Path) -> float:
    endpoint, robot = free_endpoint(), f"dmloss{run}"
    keys = Keys(robot)
    common = ("--robot", robot, "--mode", "realtime", "--seed", str(run))
    router = ("--zenoh-mode", "router", "--listen", endpoint)
    procs = [lejon_run("--state-dir", str(state_dir), "--services", "rcx-sim", *router, *common)]
    try:
        await listening(endpoint)
        client = ("--zenoh-mode", "client", "--connect", endpoint, *common)
        async with await Bus.open(BusOptions.for_client(connect=(endpoint,))) as bus:
            truth = bus.subscribe(keys.truth, TruthPose)
            # one by one, each once the one before is up (its token comes after its declarations):
            # clients that joined a router together sometimes did not get each other's data here
            for name in ("rcx-sim", "steerer", "drive-model"):
                if name != "rcx-sim":
                    procs.append(lejon_run("--state-dir", str(state_dir), "--services", name, *client))
                await bus.watch_alive(keys.alive(name)).get(30.0)
            drive_model = procs[-1]
            # a short first figure: each run then starts from a robot seen to drive
            await bus.query(keys.submit, SubmitPath([Translate(5.0)], "warm-up"), SubmitReply, timeout=5.0)
            async with asyncio.timeout(20.0):
                while await status(bus, keys, "warm-up") != "ended":
                    await asyncio.sleep(0.1)
            await bus.query(keys.submit, SubmitPath([Translate(2000.0, power=7)]), SubmitReply, timeout=5.0)
            last = await full_speed(truth)
            drive_model.kill()
            return await stand(truth, last)
    finally:
        for proc in procs:
            proc.kill()
            proc.wait(5)


async def link_loss(run: int, state_dir: Path) -> tuple[float, bool]:
    """(distance, whether the deadman said so on `rcx/event`)."""
    endpoint, robot = free_endpoint(), f"linkloss{run}"
    keys = Keys(robot)
    common = ("--robot", robot, "--seed", str(run))
    rcx = lejon_run("--state-dir", str(state_dir), "--services", "rcx-sim", "--listen", endpoint, *common)
    try:
        await listening(endpoint)
        async with await Bus.open(BusOptions.for_client(connect=(endpoint,))) as bus:
            truth = bus.subscribe(keys.truth, TruthPose)
            samples = bus.subscribe(keys.sensors, SensorSample)
            events = bus.subscribe(keys.rcx_event, RcxEvent)
            forward = (MotorOutput("forward", 7), MotorOutput("forward", 7))
            answering = True

            async def steer() -> None:
                async for sample in samples:
                    if answering:
                        bus.publish(keys.motors, MotorCommand(sample.seq, forward))

            task = asyncio.create_task(steer())
            last = await full_speed(truth)
            answering = False  # the cut: from here no command reaches the RCX
            distance = await stand(truth, last)
            task.cancel()
            deadman = False
            while (event := events.get_nowait()) is not None:
                deadman |= event.kind == "deadman"
            return distance, deadman
    finally:
        rcx.kill()
        rcx.wait(5)


def summary(name: str, distances: list[float]) -> None:
    print(f"{name}: " + ", ".join(f"{d:.1f}" for d in distances) + " cm")
    print(f"  median {statistics.median(distances):.1f} cm, max {max(distances):.1f} cm (target <= 10 cm)")


async def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=5)
    parser.add_argument("--loss", choices=["drive-model", "link", "both"], default="both")
    parser.add_argument("--state-dir", type=Path, default=Path("/tmp/lejon-stop-bench"))
    args = parser.parse_args()
    with open("/proc/loadavg") as load:
        print(f"DIDI at power 7, realtime, {args.runs} runs; load {load.read().split()[:3]}")
    if args.loss in ("drive-model", "both"):
        distances, failed = [], 0
        for i in range(args.runs * 3):  # bounded: runs whose robot never started are retried
            if len(distances) == args.runs:
                break
            try:
                distances.append(await drive_model_loss(i, args.state_dir))
            except NeverStarted:
                failed += 1
        summary("kill -9 of the drive-model (the steerer brakes)", distances)
        print(f"  ({failed} runs whose robot never started were retried: a start-up race of the processes)")
    if args.loss in ("link", "both"):
        runs = [await link_loss(i, args.state_dir) for i in range(args.runs)]
        summary(f"commands cut (the deadman, {DEADMAN_TIME_BASES} time base(s))", [d for d, _ in runs])
        print(f"  deadman event in {sum(said for _, said in runs)} of {args.runs} runs")


if __name__ == "__main__":
    asyncio.run(main())
