"""The zenoh-only example of docs/reference/keys.md runs as written against a daemon (but for the port)."""

from __future__ import annotations

import asyncio
import re
import sys
from pathlib import Path
from typing import Any

import pytest

PAGE = Path(__file__).resolve().parents[2] / "docs" / "reference" / "keys.md"


def example() -> str:
    text = PAGE.read_text(encoding="utf-8")
    block = re.search(
        r"<!-- example: zenoh-only -->\n```python\n(.*?)```\n<!-- end example: zenoh-only -->", text, re.S
    )
    assert block, "the zenoh-only example is missing from docs/reference/keys.md"
    return block.group(1)


@pytest.mark.asyncio
async def test_the_zenoh_only_example_submits_and_follows_a_figure(in_process: Any) -> None:
    async with in_process(mode="realtime", seed=1) as rig:
        code = example().replace("tcp/127.0.0.1:7447", rig.endpoint)
        proc = await asyncio.create_subprocess_exec(
            sys.executable, "-c", code, stdout=asyncio.subprocess.PIPE, stderr=asyncio.subprocess.PIPE
        )
        async with asyncio.timeout(30):
            out, err = await proc.communicate()
        assert proc.returncode == 0, err.decode()
        lines = out.decode().splitlines()  # one line at a time: the example prints under a lock
        reply = re.compile(
            r'reply \{"type":"accepted","command_id":"(zenoh-only-[0-9a-f]{8})","queue_position":0,'
            r'"figure_count":1\}'
        )
        ids = [m.group(1) for line in lines if (m := reply.fullmatch(line))]
        assert len(ids) == 1, lines
        assert f"accepted {ids[0]} 0 {{'x_cm': 0.0, 'y_cm': 0.0, 'theta_deg': 0.0}}" in lines
        assert any(line.startswith("report 1 {'x_cm': ") for line in lines)
        assert any(line.startswith(f"finished {ids[0]} 0 {{'x_cm': ") for line in lines)
        assert "ended: True" in lines
