"""The zenoh-only example of docs/bus.md runs as written against a daemon (only the port differs)."""

from __future__ import annotations

import asyncio
import re
import sys
from pathlib import Path
from typing import Any

import pytest

PAGE = Path(__file__).resolve().parents[2] / "docs" / "bus.md"


def example() -> str:
    text = PAGE.read_text(encoding="utf-8")
    block = re.search(
        r"<!-- example: zenoh-only -->\n```python\n(.*?)```\n<!-- end example: zenoh-only -->", text, re.S
    )
    assert block, "the zenoh-only example is missing from docs/bus.md"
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
        text = out.decode()  # callbacks print from zenoh's threads: lines may interleave, not strings
        assert (
            'reply {"type":"accepted","command_id":"zenoh-only-1","queue_position":0,"figure_count":1}'
            in text
        )
        assert "accepted zenoh-only-1 0" in text
        assert "report 1 {'x_cm': " in text
        assert "finished zenoh-only-1 0 {'x_cm': " in text
        assert "ended: True" in text
