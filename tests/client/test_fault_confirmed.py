"""`lejon fault` says "fault set" only when the RCX acknowledges it: under the secure router's
access control an operator's fault put is denied without an error, so the CLI says it could not
be confirmed and exits 1, and the simulated RCX runs on unfaulted; the robot identity's fault is
acknowledged (exit 0) and in force."""

from __future__ import annotations

import asyncio
import shutil
from pathlib import Path
from typing import Any

import pytest

from services.cli.main import main
from services.daemon import running_services

WAIT_S = 20.0

pytestmark = pytest.mark.skipif(shutil.which("openssl") is None, reason="needs the openssl binary")


def config_of(site: Any, user: str, password: str, tmp_path: Path) -> Path:
    """The site's client config (TLS, its CA) with this user in it, for the CLI's --zenoh-config."""
    options = site.client()
    text = Path(options.config_file).read_text()
    text = text.replace(
        'user: "operator", password: "change-me-operator"', f'user: "{user}", password: "{password}"'
    )
    path = tmp_path / f"cli-{user}.json5"
    path.write_text(text)
    return path


async def lejon(*argv: str) -> int:
    return await asyncio.wait_for(asyncio.to_thread(main, list(argv)), WAIT_S)


@pytest.mark.asyncio
async def test_a_fault_is_set_only_when_the_rcx_acknowledges_it(
    site: Any, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    operator = config_of(site, "operator", "change-me-operator", tmp_path)
    robot = config_of(site, "robot", "change-me-robot", tmp_path)
    async with running_services("didi", "didi", mode="lockstep", seed=5, bus=site.router) as running:
        assert running.rcx is not None
        for _ in range(50):  # until the router knows the robot's queryables (declarations travel)
            if await lejon("state", "--zenoh-config", str(operator), "--timeout", "0.5") == 0:
                break
        capsys.readouterr()
        assert await lejon("fault", "--block", "--zenoh-config", str(operator)) == 1
        captured = capsys.readouterr()
        assert captured.out == ""
        assert captured.err.startswith("lejon: the fault on didi could not be confirmed: the RCX did not ")
        assert "denies lejon/didi/rcx/fault to this user" in captured.err
        assert not running.rcx.core.fault.blocked  # nothing was applied
        assert await lejon("fault", "--block", "--zenoh-config", str(robot)) == 0
        assert capsys.readouterr().out.startswith('fault set on didi: {"blocked":true')
        assert running.rcx.core.fault.blocked
        assert await lejon("fault", "--zenoh-config", str(robot)) == 0  # cleared again
        assert not running.rcx.core.fault.blocked
