"""The client-library example of docs/guide/client.md runs, against the embedded daemon, not port 7447."""

import asyncio
import re
from pathlib import Path

import pytest

from lejon_bus.session import BusOptions

PAGE = Path(__file__).resolve().parents[2] / "docs" / "guide" / "client.md"


def example() -> str:
    text = PAGE.read_text(encoding="utf-8")
    block = re.search(
        r"<!-- example: client -->\n```python\n(.*?)```\n<!-- end example: client -->", text, re.S
    )
    assert block is not None, "docs/guide/client.md lost its client example"
    return block.group(1)


@pytest.mark.asyncio
async def test_the_client_page_example_runs(daemon: BusOptions, capsys: pytest.CaptureFixture[str]) -> None:
    code = example()
    assert code.count("BusOptions.for_client()") == 1
    code = code.replace("BusOptions.for_client()", f"BusOptions.for_client(connect={daemon.connect!r})")
    await asyncio.wait_for(
        asyncio.to_thread(exec, compile(code, "docs/guide/client.md", "exec"), {"__name__": "x"}), 30.0
    )
    out = capsys.readouterr().out.splitlines()
    assert out[0] == "accepted cmd-1 at queue position 0"
    assert [line.split()[:2] for line in out[1:8]] == [
        ["accepted", "0"],
        ["started", "0"], ["finished", "0"],
        ["started", "1"], ["finished", "1"],
        ["started", "2"], ["finished", "2"],
    ]  # fmt: skip
    assert out[8] == "all finished: True"
    assert out[9] == "refused: figures[0].radius_cm must be at least l/2 = 5.25 cm (half the axle), got 2"
    assert out[10].startswith("IDLE Pose(x_cm=")
