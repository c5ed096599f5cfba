"""Over a real zenoh session: a rcx-sim killed with SIGKILL and restarted
counts from sample 0 again under a new boot epoch; the steerer takes it as the new baseline at
once, so the next figure runs (it used to fail with `no odometry for 2 s` for as long as the old
one had run). A steerer killed at full speed: the robot brakes within the loss bound."""

from __future__ import annotations

import asyncio
import math
import time
from pathlib import Path
from typing import Any

import pytest
from test_e2e_processes import exit_code, listening

from lejon_bus.profile import load_profile
from schemas.drive import Accepted
from schemas.figures import Translate
from schemas.rcx import TruthPose
from schemas.steer import SteerOdometry
from services.drive_model.loss import loss_bound_cm

DIDI = load_profile("didi")


async def gone(watch: Any, timeout: float = 10.0) -> None:
    """Until the watched liveliness token goes away."""
    try:
        async with asyncio.timeout(timeout):
            while (await watch.get(timeout)).alive:
                pass
    finally:
        await watch.close()


@pytest.mark.asyncio
async def test_a_restarted_rcx_sim_runs_the_next_figure(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    common = ("--mode", "lockstep", "--robot", "e1", "--log-level", "INFO")  # fast: many samples soon
    daemon.start("services", tmp_path, "--services", "drive-model,steerer", "--listen", endpoint, *common)
    await listening(endpoint)
    rcx = daemon.start("rcx-sim", tmp_path, "--services", "rcx-sim", "--connect", endpoint, *common)
    async with client_at("e1", endpoint) as rig:
        await rig.ready()
        assert isinstance(await rig.submit([Translate(200.0)], "before"), Accepted)
        (end,) = await rig.terminals(1)
        assert end.kind == "finished" and end.seq is not None and end.seq > 30  # the old clock ran on
        watch = rig.client.watch_alive(rig.keys.alive("rcx-sim"))
        rcx.kill()  # SIGKILL: no goodbye
        assert await exit_code(rcx, 5.0) == -9
        await gone(watch)
        daemon.start("rcx-sim-2", tmp_path, "--services", "rcx-sim", "--connect", endpoint, *common)
        await rig.ready()
        start = time.monotonic()
        assert isinstance(await rig.submit([Translate(20.0)], "after"), Accepted)
        while (await rig.reports.get(5.0)).command_id != "after":  # the first figure's are still queued
            pass
        to_report = time.monotonic() - start
        (end,) = await rig.terminals(1)
        assert (end.kind, end.command_id) == ("finished", "after"), end.reason
        assert end.pose.x_cm > 15.0
    print(f"restarted rcx-sim: first report of the next figure {to_report * 1000:.0f} ms after its submit")
    assert "the RCX restarted (boot epoch" in daemon.log("services")


@pytest.mark.asyncio
@pytest.mark.parametrize("rcx_apart", [False, True], ids=["rcx-beside-drive-model", "three-processes"])
async def test_killing_the_steerer_at_full_speed_brakes_within_the_loss_bound(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path, rcx_apart: bool
) -> None:
    """The drive-model tells the RCX to brake as soon as the steerer's token goes (it
    used to float after the deadman's 5 time bases and coast about 48 cm), and the ticks driven
    after the last odometry are counted from the RCX's cumulative counts into the pose (it used to
    stay at the last odometry without any sign that it was wrong). The drive-model subscribes to
    the samples only then: in the RCX's process (delivered on the loop) or across processes."""
    endpoint = endpoint_factory()
    common = ("--mode", "realtime", "--robot", "e2", "--seed", "1")
    services = "drive-model" if rcx_apart else "drive-model,rcx-sim"
    daemon.start("services", tmp_path, "--services", services, "--listen", endpoint, *common)
    await listening(endpoint)
    if rcx_apart:
        daemon.start("rcx-sim", tmp_path, "--services", "rcx-sim", "--connect", endpoint, *common)
    steerer = daemon.start("steerer", tmp_path, "--services", "steerer", "--connect", endpoint, *common)
    async with client_at("e2", endpoint) as rig:
        await rig.ready()
        odometry = rig.client.subscribe(rig.keys.steer_odometry, SteerOdometry)
        truths: dict[int, TruthPose] = {}
        await rig.submit([Translate(2000.0, power=7)], "full-speed")
        while (await rig.reports.get(10.0)).time_base < 10:
            pass
        while (newer := rig.truth.get_nowait()) is not None:
            truths[newer.seq] = newer
        steerer.kill()
        failed = await rig.until("failed", timeout=5.0)
        assert "steerer not alive" in failed.reason
        poses = [await rig.truth.get(5.0) for _ in range(3)]
        while not poses[-1].pose == poses[-2].pose == poses[-3].pose and len(poses) < 50:
            poses.append(await rig.truth.get(5.0))
        assert poses[-1].pose == poses[-2].pose == poses[-3].pose, "still moving"
        truths.update((t.seq, t) for t in poses)
        # measured from the truth of the sample the drive-model's last odometry came from (its pose
        # is the failed event's), by seq: at or before the kill, so no shorter than the way after
        # it, and whatever a loaded machine delays this test's own view of the truth by
        sent: list[SteerOdometry] = []
        while (o := odometry.get_nowait()) is not None:
            sent.append(o)
        anchor = [o.seq for o in sent if o.pose == failed.pose]
        assert anchor, "the failed event's pose is none of the steerer's odometry"
        start = truths[anchor[-1]]
        travelled = math.hypot(poses[-1].pose.x_cm - start.pose.x_cm, poses[-1].pose.y_cm - start.pose.y_cm)
        bound = loss_bound_cm(DIDI)
        print(f"travelled {travelled:.1f} cm from the last odometry on, steerer killed (≤ {bound:.1f} cm)")
        # the README promises at most 10 cm; the drive-model's own bound is 9.9 cm (5.3 measured here;
        # 48 cm when the deadman floated the motors)
        assert bound <= 10.0
        assert travelled <= bound
        for _ in range(50):  # the drive-model counts the coasting from the RCX once it stands
            state = await rig.state()
            if not state.pose_uncertain:
                break
            await asyncio.sleep(0.1)
        assert not state.pose_uncertain and state.pose_uncertainty_cm == 0.0
        accounted = state.pose.x_cm - failed.global_pose.x_cm  # beyond the last odometry's pose
        print(f"the pose took {accounted:.1f} cm driven after the last odometry (truth {travelled:.1f} cm)")
        assert accounted == pytest.approx(travelled, abs=1.5)  # a tick is 0.8 cm; slip and play
    log = daemon.log("services")
    assert "the RCX is told to brake" in log and "taken into the pose" in log
    assert "following the RCX's samples to account the coast" in log
