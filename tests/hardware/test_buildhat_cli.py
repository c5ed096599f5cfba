"""The user's Build HAT path through the CLI, as processes: `lejon fake-device buildhat` serves a
fake HAT on a pty, `lejon hardware check --spin` finds it, `lejon run --hardware buildhat
--device PATH` drives a figure on it for a client over zenoh."""

from __future__ import annotations

import asyncio
import signal
import socket
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from lejon_bus.client import LejonClient
from lejon_bus.session import BusOptions
from schemas.figures import Translate

LEJON = [sys.executable, "-m", "services.cli.main"]


def free_endpoint() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return f"tcp/127.0.0.1:{s.getsockname()[1]}"


@pytest.fixture(scope="module")
def fake_hat() -> Iterator[str]:
    """`lejon fake-device buildhat`: the pty path it prints (one for the module: a host may close
    the path and open it again, as after a restart)."""
    proc = subprocess.Popen(
        [*LEJON, "fake-device", "buildhat", "--no-noise"], stdout=subprocess.PIPE, text=True
    )
    try:
        assert proc.stdout is not None
        path = proc.stdout.readline().strip()
        assert path.startswith("/dev/pts/"), path
        yield path
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=10) == 0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def test_hardware_check_spins_the_fake_hat_wheels(fake_hat: str) -> None:
    done = subprocess.run(
        [*LEJON, "hardware", "check", "--hardware", "buildhat", "--device", fake_hat, "--spin"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 0, done.stderr
    assert f"Build HAT on {fake_hat}: firmware 1737564117" in done.stdout
    assert "left wheel: commanded forward, counted +" in done.stdout
    assert "right wheel: commanded forward, counted +" in done.stdout


def test_hardware_check_says_when_no_hat_answers() -> None:
    done = subprocess.run(
        [*LEJON, "hardware", "check", "--hardware", "buildhat", "--device", "/nonexistent/serial0"],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert done.returncode == 4
    assert "no Build HAT on /nonexistent/serial0" in done.stderr


@pytest.mark.asyncio
async def test_lejon_run_hardware_buildhat_drives_a_figure(fake_hat: str, tmp_path: Path) -> None:
    endpoint = free_endpoint()
    log = (tmp_path / "daemon.log").open("w")
    daemon = subprocess.Popen(
        [
            *LEJON,
            "run",
            "--hardware",
            "buildhat",
            "--device",
            fake_hat,
            "--robot",
            "hat",
            "--listen",
            endpoint,
        ],
        stderr=log,
        text=True,
    )
    try:
        options = BusOptions.for_client(connect=(endpoint,), extra={"connect/timeout_ms": "20000"})
        async with LejonClient("hat", options) as client:
            async with asyncio.timeout(30.0):
                while True:  # until the daemon is up and its bridge has the HAT
                    alive = await client.bus.alive(client.keys.alive_all, timeout=2.0)
                    if {k.rsplit("/", 1)[-1] for k in alive} >= {"drive-model", "steerer", "rcx"}:
                        break
                    await asyncio.sleep(0.2)
            handle = await client.submit([Translate(30.0)], "hat-run")
            ends = await handle.finished(timeout=30.0)
            assert [e.kind for e in ends] == ["finished"]
            assert 25.0 < ends[0].pose.x_cm < 35.0
        daemon.send_signal(signal.SIGINT)
        assert daemon.wait(timeout=10) == 0
    finally:
        if daemon.poll() is None:
            daemon.kill()
            daemon.wait(timeout=10)
        log.close()
        err = (tmp_path / "daemon.log").read_text()
        assert "Traceback" not in err, err
