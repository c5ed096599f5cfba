"""The fault soak, short: a few hundred commands from three clients while the services are killed
with SIGKILL and restarted (benchmarks/soak.py; the long run's figures are in docs/design/reliability.md)."""

from __future__ import annotations

import asyncio
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.asyncio
async def test_a_short_soak_loses_nothing_and_doubles_nothing() -> None:
    proc = await asyncio.create_subprocess_exec(
        *[sys.executable, str(ROOT / "benchmarks" / "soak.py"), "--commands", "300", "--restarts", "4"],
        *["--clients", "3", "--seed", "7", "--json"],
        cwd=ROOT,
        stdout=asyncio.subprocess.PIPE,
        stderr=asyncio.subprocess.PIPE,
    )
    async with asyncio.timeout(120):
        out, err = await proc.communicate()
    result = json.loads(out.decode().strip().splitlines()[-1])
    assert proc.returncode == 0, (result, err.decode()[-2000:])
    assert result["commands"] == 300 and result["restarts_total"] == 4 and result["accepted_figures"] > 100
    assert result["paths_without_exactly_one_terminal_per_figure"] == 0
    assert result["events_seen_twice"] == 0 and result["unanswered"] == 0 and result["unrecovered"] == []
    assert result["refused"]  # the out-of-range figures were refused, never accepted
