"""Faults on demand and stalls detected over the bus: `lejon fault --block` holds the
simulated robot; the drive-model fails the figure `stalled` within one second of its time bases,
with its partial pose, and the motors brake; cleared, the next figure runs."""

from __future__ import annotations

import asyncio
from typing import Any

import pytest

from schemas.drive import Done, MotionEvent, Pause, Resume
from schemas.figures import Translate
from schemas.rcx import MotorCommand, RcxFault
from services.cli.main import main
from services.drive_model.stall import STALL_S


async def _fault_from_the_cli(rig: Any, command_id: str, *flags: str) -> MotionEvent:
    """`lejon fault FLAGS` on the running figure, held paused while the CLI (its own session, a
    second or so under load) sets it, so that it lands mid-figure however fast the lockstep runs;
    resumed once the daemon has had it. The `paused` event."""
    await rig.until("started", timeout=10.0)
    assert await rig.control(Pause()) == Done("PAUSED", [command_id])
    paused = await rig.until("paused", timeout=10.0)
    seen = rig.client.subscribe(rig.keys.fault, RcxFault)
    assert await asyncio.to_thread(main, ["fault", *flags, "--connect", rig.endpoint]) == 0
    await seen.get(10.0)  # routed through the daemon's session: the rcx-sim has it
    assert await rig.control(Resume()) == Done("MOVING", [command_id])
    return paused


@pytest.mark.asyncio
async def test_a_blocked_robot_fails_stalled_within_a_second_and_brakes(in_process: Any) -> None:
    async with in_process(mode="lockstep", seed=6) as rig:
        motors = rig.client.subscribe(rig.keys.motors, MotorCommand)
        await rig.submit([Translate(400.0, power=2)], "blocked")  # long: the pause lands in it
        paused = await _fault_from_the_cli(rig, "blocked", "--block")
        failed = await rig.until("failed", timeout=10.0)
        assert failed.command_id == "blocked" and failed.reason.startswith("stalled: the wheels did not move")
        assert failed.pose.x_cm > paused.pose.x_cm - 0.01  # the partial pose it reached
        reports = []
        while (report := rig.reports.get_nowait()) is not None:
            reports.append(report)
        still = [r for r in reports if r.state == "MOVING" and r.pose == failed.pose]  # held, driven
        assert still and reports[-1].pose == failed.pose
        print(f"stalled after {still[-1].time_base - still[0].time_base} still time bases")
        assert still[-1].time_base - still[0].time_base <= 10 * STALL_S  # DIDI: 1 s = 10 time bases
        stop = await motors.get(5.0)
        while not all(m.mode == "stop" for m in stop.motors):
            stop = await motors.get(5.0)
        assert await asyncio.to_thread(main, ["fault", "--connect", rig.endpoint]) == 0  # cleared
        await rig.submit([Translate(10.0)], "free")
        assert (await rig.until("finished", timeout=10.0)).command_id == "free"


@pytest.mark.asyncio
async def test_a_stalled_wheel_turns_the_robot_about_it_and_the_figure_fails_stalled(in_process: Any) -> None:
    # `lejon fault --stall left`: the left motor jams, the right wheel drives on and turns the robot
    # left about the jammed one until nothing moves any more; the figure fails `stalled` with the
    # pose it reached; cleared, the next figure runs
    async with in_process(mode="lockstep", seed=6) as rig:
        await rig.submit([Translate(400.0, power=2)], "jammed")
        await _fault_from_the_cli(rig, "jammed", "--stall", "left")
        try:
            failed = await rig.until("failed", timeout=20.0)
        except TimeoutError:
            raise AssertionError([(e.kind, e.command_id, e.reason) for e in rig.seen]) from None
        assert failed.command_id == "jammed" and failed.reason.startswith("stalled")
        assert failed.pose.theta_deg > 4.5  # the right wheel turned the robot left, about the left
        assert await asyncio.to_thread(main, ["fault", "--connect", rig.endpoint]) == 0
        await rig.submit([Translate(10.0)], "free")
        assert (await rig.until("finished", timeout=10.0)).command_id == "free"
