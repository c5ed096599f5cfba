"""The services as separate `lejon run` processes: lockstep equality, a killed steerer, SIGTERM."""

from __future__ import annotations

import asyncio
import socket
import time
from pathlib import Path
from typing import Any

import pytest

from lejon_bus.profile import load_profile
from schemas.drive import Accepted
from schemas.figures import Curve, Figure, Rotate, Translate
from services.harness.lockstep import simulate

DIDI = load_profile("didi")
PATH: list[Figure] = [Translate(30.0), Curve(25.0, 90.0), Rotate(-45.0)]


async def listening(endpoint: str, timeout: float = 15.0) -> None:
    """Until a TCP endpoint accepts (a process that is starting up; bounded polling)."""
    host, port = endpoint.removeprefix("tcp/").rsplit(":", 1)
    deadline = time.monotonic() + timeout
    while True:
        try:
            with socket.create_connection((host, int(port)), timeout=0.2):
                return
        except OSError:
            if time.monotonic() > deadline:
                raise
            await asyncio.sleep(0.05)


async def three_processes(daemon: Any, tmp_path: Path, endpoint: str, *common: str) -> None:
    daemon.start("drive-model", tmp_path, "--services", "drive-model", "--listen", endpoint, *common)
    await listening(endpoint)
    for name in ("steerer", "rcx-sim"):
        daemon.start(name, tmp_path, "--services", name, "--connect", endpoint, *common)


async def exit_code(proc: Any, timeout: float) -> int:
    async with asyncio.timeout(timeout):
        while (code := proc.poll()) is None:
            await asyncio.sleep(0.02)  # polling a child process's exit
    return int(code)


@pytest.mark.asyncio
async def test_three_processes_in_lockstep_equal_the_harness_bit_for_bit(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    await three_processes(daemon, tmp_path, endpoint, "--mode", "lockstep", "--seed", "12", "--robot", "p3")
    async with client_at("p3", endpoint) as rig:
        await rig.ready()
        assert isinstance(await rig.submit(PATH, command_id="three"), Accepted)
        ends = await rig.terminals(len(PATH), timeout=30.0)
        expected = simulate(DIDI, PATH, seed=12)
        assert [e.kind for e in ends] == ["finished"] * len(PATH)
        assert [e.pose for e in ends] == [f.odometry for f in expected.figures]
        # the profile's own controller, lejon, with MoveMentor's moves: they ran, over the bus too
        assert [e.corrections for e in ends] == [f.corrections for f in expected.figures]
        assert sum(f.corrections for f in expected.figures) > 0
        assert ends[-1].seq is not None
        while (truth := await rig.truth.get(5.0)).seq < ends[-1].seq + 1:
            pass
        assert truth.pose == expected.truth
    for name, proc in daemon.procs.items():
        proc.terminate()
        assert await exit_code(proc, 5.0) == 0, daemon.log(name)


@pytest.mark.asyncio
async def test_router_topology_from_the_deploy_configs(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    """drive-model as the router (deploy/zenoh/router.json5), steerer and rcx-sim as its clients."""
    endpoint = endpoint_factory()
    zenoh_dir = Path(__file__).resolve().parents[2] / "deploy" / "zenoh"
    common = ("--mode", "lockstep", "--seed", "13", "--robot", "r2")
    router = ("--zenoh-config", str(zenoh_dir / "router.json5"), "--listen", endpoint)
    daemon.start("drive-model", tmp_path, "--services", "drive-model", *router, *common)
    await listening(endpoint)
    client = ("--zenoh-config", str(zenoh_dir / "client.json5"), "--connect", endpoint)
    for name in ("steerer", "rcx-sim"):
        daemon.start(name, tmp_path, "--services", name, *client, *common)
    async with client_at("r2", endpoint) as rig:
        await rig.ready()
        await rig.submit(PATH)
        ends = await rig.terminals(len(PATH), timeout=30.0)
        assert [e.pose for e in ends] == [f.odometry for f in simulate(DIDI, PATH, seed=13).figures]


@pytest.mark.asyncio
async def test_killing_the_steerer_mid_figure_fails_it_and_the_motors_stop(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    await three_processes(daemon, tmp_path, endpoint, "--mode", "realtime", "--robot", "k1")
    async with client_at("k1", endpoint) as rig:
        await rig.ready()
        await rig.submit([Translate(300.0)], command_id="doomed")
        while (await rig.reports.get(5.0)).pose.x_cm < 2.0:  # the robot is on its way
            pass
        daemon.procs["steerer"].kill()
        failed = await rig.until("failed", timeout=5.0)
        assert failed.command_id == "doomed" and "steerer" in failed.reason
        assert failed.pose.x_cm > 1.0  # it had moved
        deadman = await rig.rcx_events.get(5.0)
        while deadman.kind != "deadman":
            deadman = await rig.rcx_events.get(5.0)
        while rig.truth.get_nowait() is not None:
            pass
        # braked (by the drive-model at once, by the deadman at the latest), standing
        poses = [await rig.truth.get(2.0) for _ in range(3)]
        while not poses[-1].pose == poses[-2].pose == poses[-3].pose and len(poses) < 40:
            poses.append(await rig.truth.get(2.0))
        assert poses[-1].pose == poses[-2].pose == poses[-3].pose, f"still moving after {len(poses)} poses"
        # no figure starts while the steerer is absent; it starts when a steerer comes back
        assert await rig.submit([Translate(10.0)], command_id="later") == Accepted("later", 0, 1)
        state = await rig.state()
        assert (state.state, state.steerer_alive, [p.command_id for p in state.queue]) == (
            "IDLE",
            False,
            ["later"],
        )
        daemon.start("steerer-2", tmp_path, "--services", "steerer", "--connect", endpoint, "--robot", "k1")
        started = await rig.until("started", timeout=15.0)
        assert started.command_id == "later"
        assert (await rig.until("finished", timeout=15.0)).command_id == "later"


@pytest.mark.asyncio
async def test_lockstep_rcx_fails_loudly_when_the_steerer_vanishes(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    await three_processes(
        daemon, tmp_path, endpoint, "--mode", "lockstep", "--robot", "t1", "--lockstep-timeout", "1.0"
    )
    async with client_at("t1", endpoint) as rig:
        await rig.ready()
        await rig.submit([Translate(5000.0)], command_id="long")
        await rig.reports.get(10.0)
        daemon.procs["steerer"].kill()
        failed = await rig.until("failed", timeout=10.0)
        assert "steerer" in failed.reason, failed
        event = await rig.rcx_events.get(5.0)
        while event.kind != "lockstep-timeout":
            event = await rig.rcx_events.get(5.0)
        assert "no motor command for sample" in event.reason
        assert await exit_code(daemon.procs["rcx-sim"], 5.0) == 1
        assert "lockstep timeout" in daemon.log("rcx-sim")


@pytest.mark.asyncio
async def test_sigterm_cancels_the_running_figure_and_exits_0_within_2_s(
    daemon: Any, client_at: Any, endpoint_factory: Any, tmp_path: Path
) -> None:
    endpoint = endpoint_factory()
    proc = daemon.start("all", tmp_path, "--listen", endpoint, "--robot", "s1")
    await listening(endpoint)
    async with client_at("s1", endpoint) as rig:
        await rig.ready()
        await rig.submit([Translate(300.0), Rotate(90.0)], command_id="stopped")
        while (await rig.reports.get(5.0)).pose.x_cm < 2.0:  # the robot is on its way
            pass
        proc.terminate()
        signalled = time.monotonic()
        ends = [await rig.until("cancelled", timeout=2.0), await rig.until("cancelled", timeout=2.0)]
        assert [(e.command_id, e.figure_index) for e in ends] == [("stopped", 0), ("stopped", 1)]
        assert ends[0].reason == "daemon stopping" and ends[0].pose.x_cm > 1.0
        stopped = await rig.rcx_events.get(2.0)
        while stopped.kind != "stopped":
            stopped = await rig.rcx_events.get(2.0)
        assert await exit_code(proc, 2.5) == 0, daemon.log("all")
        assert time.monotonic() - signalled < 2.0
        assert "signal received: stopping" in daemon.log("all")
