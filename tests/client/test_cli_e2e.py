"""The client CLI against the embedded lockstep daemon: output, JSON lines and exit codes 0/1/2."""

import asyncio
import json
from pathlib import Path
from typing import Any

import pytest

from lejon_bus.client import LejonClient
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.figures import Rotate, Translate
from services.cli.main import main
from services.harness.lockstep import simulate

DIDI = load_profile("didi")
WAIT_S = 20.0


async def lejon(*argv: str) -> int:
    """`lejon ARGV` in a thread: the CLI runs its own event loop, the daemon runs on this one."""
    return await asyncio.wait_for(asyncio.to_thread(main, list(argv)), WAIT_S)


def connect(daemon: BusOptions) -> list[str]:
    return ["--connect", *daemon.connect]


def json_lines(text: str) -> list[dict[str, Any]]:
    return [json.loads(line) for line in text.splitlines() if line.strip()]


@pytest.mark.asyncio
async def test_send_wait_json_prints_every_event_and_exits_0(
    daemon: BusOptions, seed: int, capsys: pytest.CaptureFixture[str]
) -> None:
    assert await lejon("send", "translate", "30", "--id", "t30", "--wait", "--json", *connect(daemon)) == 0
    lines = json_lines(capsys.readouterr().out)
    assert [(e["kind"], e["command_id"], e["figure_index"]) for e in lines] == [
        ("accepted", "t30", 0),
        ("started", "t30", 0),
        ("finished", "t30", 0),
    ]
    assert all(
        {"kind", "command_id", "figure_index", "pose", "global_pose", "reason"} <= e.keys() for e in lines
    )
    pose = simulate(DIDI, [Translate(30.0)], seed=seed).odometry
    assert lines[-1]["pose"] == {"x_cm": pose.x_cm, "y_cm": pose.y_cm, "theta_deg": pose.theta_deg}
    assert lines[-1]["global_pose"] == lines[-1]["pose"]


@pytest.mark.asyncio
async def test_send_without_wait_and_state(daemon: BusOptions, capsys: pytest.CaptureFixture[str]) -> None:
    assert await lejon("send", "rotate", "90", "--power", "5", *connect(daemon)) == 0
    assert capsys.readouterr().out == "accepted cmd-1: 1 figure, queue position 0\n"
    async with LejonClient("didi", daemon) as client:  # FIFO: once this ends, so has cmd-1
        await (await client.submit([Translate(5.0)])).finished(WAIT_S)
    assert await lejon("state", "--json", *connect(daemon)) == 0
    state = json.loads(capsys.readouterr().out)
    assert (state["state"], state["current"], state["queue"]) == ("IDLE", None, [])
    assert state["steerer_alive"] and state["rcx_alive"]
    assert await lejon("state", *connect(daemon)) == 0
    text = capsys.readouterr().out
    assert text.startswith("state    IDLE  (steerer alive, rcx alive)\npose     x ")


@pytest.mark.asyncio
async def test_path_file_waits_for_every_figure(
    daemon: BusOptions, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    file = tmp_path / "square.toml"
    file.write_text(
        '[[figures]]\ntype = "translate"\ndistance_cm = 20\n\n'
        '[[figures]]\ntype = "rotate"\nangle_deg = 90\n\n'
        '[[figures]]\ntype = "curve"\nradius_cm = 20\nangle_deg = -90\npower = 6\n'
    )
    assert await lejon("path", str(file), "--id", "sq", "--wait", *connect(daemon)) == 0
    lines = capsys.readouterr().out.splitlines()
    assert [line.split()[:3] for line in lines] == [
        ["accepted", "sq", "#0"],
        ["started", "sq", "#0"], ["finished", "sq", "#0"],
        ["started", "sq", "#1"], ["finished", "sq", "#1"],
        ["started", "sq", "#2"], ["finished", "sq", "#2"],
    ]  # fmt: skip


@pytest.mark.asyncio
async def test_refused_commands_exit_2_naming_field_and_rule(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    assert await lejon("send", "curve", "3", "90", *connect(daemon)) == 2
    assert capsys.readouterr().err == (
        "lejon: refused figures[0].radius_cm: must be at least l/2 = 5.25 cm (half the axle), got 3\n"
    )
    assert await lejon("send", "translate", "10", "--power", "8", *connect(daemon)) == 2
    assert "refused figures[0].power: must be a power level from 0 to 7, got 8" in capsys.readouterr().err
    assert await lejon("cancel", "nope", *connect(daemon)) == 2
    assert (
        capsys.readouterr().err == "lejon: refused command_id: no running or queued path has the id 'nope'\n"
    )
    assert await lejon("resume", *connect(daemon)) == 2
    assert "lejon: refused state: cannot resume in state IDLE" in capsys.readouterr().err
    assert await lejon("send", "translate", "10", "--wait", *connect(daemon)) == 0  # still serving


@pytest.mark.asyncio
async def test_wait_exits_1_when_the_path_is_cancelled(
    realtime: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    async with LejonClient("didi", realtime) as client:
        events = client.events()
        waiting = asyncio.create_task(
            lejon("send", "translate", "20000", "--id", "far", "--wait", *connect(realtime))
        )
        async with asyncio.timeout(WAIT_S):
            while (await events.get(WAIT_S)).kind != "started":
                pass
    assert await lejon("pause", *connect(realtime)) == 0
    assert await lejon("cancel", "--all", *connect(realtime)) == 0
    assert await waiting == 1
    out = capsys.readouterr().out.splitlines()  # the waiting send's lines and the others', interleaved
    assert "pause done, state PAUSED: far" in out
    assert "cancelled far, state IDLE" in out
    ends = [line for line in out if line.startswith("cancelled far #0")]
    assert len(ends) == 1 and ends[0].endswith("(cancelled by a client)")


@pytest.mark.asyncio
async def test_watch_prints_one_json_line_per_event(
    daemon: BusOptions, capsys: pytest.CaptureFixture[str]
) -> None:
    watching = asyncio.create_task(lejon("watch", "--events", "--json", "--count", "3", *connect(daemon)))
    async with LejonClient("didi", daemon) as client:
        for _ in range(20):  # until the watcher has seen three events (its subscription needs a moment)
            await (await client.submit([Translate(5.0)])).finished(WAIT_S)
            if watching.done():
                break
    assert await watching == 0
    lines = json_lines(capsys.readouterr().out)
    assert len(lines) == 3
    assert all(e["kind"] in ("accepted", "started", "finished") for e in lines)
    assert all(e["command_id"].startswith("cmd-") for e in lines)


@pytest.mark.asyncio
async def test_watch_with_reports(daemon: BusOptions, capsys: pytest.CaptureFixture[str]) -> None:
    watching = asyncio.create_task(lejon("watch", "--count", "8", *connect(daemon)))
    async with LejonClient("didi", daemon) as client:
        for _ in range(20):
            await (await client.submit([Translate(30.0)])).finished(WAIT_S)
            if watching.done():
                break
    assert await watching == 0
    lines = capsys.readouterr().out.splitlines()
    assert len(lines) == 8
    assert any(line.startswith("report    cmd-") and " MOVING " in line for line in lines)


@pytest.mark.asyncio
async def test_a_heading_past_a_turn_prints_wrapped_with_its_turns(
    daemon: BusOptions, seed: int, capsys: pytest.CaptureFixture[str]
) -> None:
    """rotate 400: the finished line's heading as a compass reads it (about 40°) and `+1 turn`;
    `--json` keeps the unwrapped heading."""
    assert await lejon("send", "rotate", "400", "--id", "r400", "--wait", *connect(daemon)) == 0
    finished = capsys.readouterr().out.splitlines()[-1]
    theta = simulate(DIDI, [Rotate(400.0)], seed=seed).odometry.theta_deg
    assert 390.0 < theta < 410.0
    assert finished.startswith("finished  r400 #0")
    assert finished.count(f"θ {theta - 360.0:8.2f}° (+1 turn)") == 2, finished  # local and global
    assert await lejon("state", "--json", *connect(daemon)) == 0
    assert json.loads(capsys.readouterr().out)["pose"]["theta_deg"] == theta
