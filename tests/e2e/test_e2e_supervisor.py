"""The drive-model supervises every figure: when it dies the steerer brakes, and a drive-model
(restarted, or another one) cancels motion it did not start. Real processes and sessions over zenoh."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path
from typing import Any

import pytest
from test_e2e_processes import listening

from schemas.common import Pose, WheelPair
from schemas.drive import Accepted
from schemas.figures import Translate
from schemas.rcx import TruthPose
from schemas.steer import SteerCancel, SteerCommand, SteerOdometry

ROOT = Path(__file__).resolve().parents[2]
STAND_CM = 15.0
"""Asserted here: the steerer brakes within a time base of the token's loss, about 5 cm at DIDI's
top speed plus ~3 ticks of braking (benchmarks/stop_on_supervisor_loss.py measures it); without
the watch the robot drove the figure to its end (298.7 cm of 300)."""


async def full_speed(rig: Any, limit: int = 100) -> TruthPose:
    """The first true pose at DIDI's top speed: 6 ticks (4.9 cm) since the one before (bounded)."""
    before = await rig.truth.get(5.0)
    for _ in range(limit):
        now = await rig.truth.get(2.0)
        if now.seq == before.seq + 1 and now.pose.x_cm - before.pose.x_cm > 4.5:
            return now
        before = now
    raise AssertionError(f"not at full speed after {limit} samples: {before}")


async def standing(rig: Any, limit: int = 60) -> TruthPose:
    """The first true pose after which the robot stood for three samples (bounded)."""
    poses = [await rig.truth.get(2.0) for _ in range(3)]
    while not poses[-1].pose == poses[-2].pose == poses[-3].pose:
        assert len(poses) < limit, f"still moving after {len(poses)} samples"
        poses.append(await rig.truth.get(2.0))
    return poses[-1]


@pytest.mark.asyncio
async def test_a_killed_drive_model_stops_the_robot_and_its_successor_drives_on(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    common = ("--mode", "realtime", "--robot", "sv1", "--seed", "4")
    # a bare router (`lejon router`) and the three services as its clients (deploy's topology)
    router = subprocess.Popen(
        [sys.executable, "-m", "services.cli.main", "router", "--listen", endpoint],
        cwd=ROOT,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    try:
        await listening(endpoint)
        await drive_model_killed(daemon, client_at, endpoint, tmp_path, common)
    finally:
        router.terminate()
        router.wait(5)


async def drive_model_killed(
    daemon: Any, client_at: Any, endpoint: str, tmp_path: Path, common: tuple[str, ...]
) -> None:
    client = ("--zenoh-mode", "client", "--connect", endpoint, *common)
    async with client_at("sv1", endpoint) as rig:
        for name in ("rcx-sim", "steerer", "drive-model"):
            daemon.start(name, tmp_path, "--services", name, *client)
        await rig.ready()
        # the first figure after start-up: the kernels were compiled before the tokens (warm_up)
        assert isinstance(await rig.submit([Translate(300.0)], command_id="orphan"), Accepted)
        last = await full_speed(rig)
        daemon.procs["drive-model"].kill()
        end = await standing(rig)
        travelled = math.hypot(end.pose.x_cm - last.pose.x_cm, end.pose.y_cm - last.pose.y_cm)
        print(f"after kill -9 of the drive-model at full speed: {travelled:.1f} cm to the stand")
        assert travelled < STAND_CM
        assert end.pose.x_cm < 100.0  # far from the figure's end
        assert "the drive-model is gone" in daemon.log("steerer")
        # a new drive-model: nothing runs, the steerer takes its figure
        daemon.start("drive-model-2", tmp_path, "--services", "drive-model", *client)
        state = await rig.ready()
        assert state.state == "IDLE"
        await rig.submit([Translate(20.0)], command_id="after")
        assert (await rig.until("finished", timeout=15.0)).command_id == "after"


@pytest.mark.asyncio
async def test_odometry_of_a_figure_the_drive_model_did_not_start_is_cancelled(in_process: Any) -> None:
    async with in_process(mode="realtime", seed=5) as rig:
        commands = rig.client.subscribe(rig.keys.steer_command, SteerCommand)
        stray = SteerOdometry(
            seq=1, command_id="cmd-41", figure_index=2, time_base=3, pose=Pose(4.0),
            ticks=WheelPair(5, 5), drift_error=0.0,
        )  # fmt: skip
        rig.client.publish(rig.keys.steer_odometry, stray)
        cancel = await commands.get(5.0)
        assert cancel == SteerCancel("cmd-41", 2)
        state = await rig.state()
        assert state.state == "IDLE" and state.pose == Pose()  # nothing else changed
