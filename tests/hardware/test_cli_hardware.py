"""`lejon hardware check`, `lejon run --hardware nxt` and `lejon fake-device nxt`, as a user runs
them: against a fake brick, through nxt-python."""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from lejon_bus.profile import load_profile
from services.cli.main import main
from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick
from services.hardware.nxt.firmware import Wiring

LEJON = [sys.executable, "-m", "services.cli.main"]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def test_check_prints_the_brick_and_says_which_way_each_motor_counted(capsys: Any) -> None:
    with FakeBrick(load_profile("nxt"), LATENCIES["usb"]) as brick:
        host, port = brick.serve_socket()
        assert main(["hardware", "check", "--transport", f"socket:{host}:{port}", "--spin"]) == 0
    out = capsys.readouterr().out
    assert "firmware 1.29" in out and "battery: 7.90 V" in out and "left motor B, right motor C" in out
    assert out.count("its encoder counts with it") == 2 and "counted +" in out


def test_check_finds_a_motor_in_another_port(capsys: Any) -> None:
    with FakeBrick(load_profile("nxt"), LATENCIES["none"], wiring=Wiring("A", "C")) as brick:
        host, port = brick.serve_socket()  # the left motor is in A, the profile says B
        assert main(["hardware", "check", "--transport", f"socket:{host}:{port}", "--spin"]) == 0
    out = capsys.readouterr().out
    assert "left motor (B) forward: counted +0 (none), did not count" in out
    assert "right motor (C) forward: counted +" in out


def test_check_without_a_brick_says_where_it_looked(capsys: Any) -> None:
    assert main(["hardware", "check", "--transport", f"socket:127.0.0.1:{free_port()}"]) == 4
    assert "no NXT brick found over socket" in capsys.readouterr().err


def test_a_bad_transport_is_refused(capsys: Any) -> None:
    assert main(["run", "--hardware", "nxt", "--transport", "serial:COM1"]) == 2
    assert "invalid transport" in capsys.readouterr().err


def test_run_with_a_fake_device_process_drives_a_figure(tmp_path: Path) -> None:
    """`lejon fake-device nxt` in one process, `lejon run --hardware nxt --transport socket:...`
    in another, `lejon send ... --wait` in a third: the whole hardware path a user can try."""
    brick_port, zenoh = free_port(), f"tcp/127.0.0.1:{free_port()}"
    env = {**os.environ, "LEJON_STATE_DIR": str(tmp_path)}
    fake = subprocess.Popen([*LEJON, "fake-device", "nxt", "--listen", f"127.0.0.1:{brick_port}"],
                            stdout=subprocess.PIPE, text=True, env=env)  # fmt: skip
    daemon = None
    try:
        assert fake.stdout is not None and f"socket:127.0.0.1:{brick_port}" in fake.stdout.readline()
        transport = f"socket:127.0.0.1:{brick_port}"
        with open(tmp_path / "daemon.log", "w") as log:
            daemon = subprocess.Popen([*LEJON, "run", "--hardware", "nxt", "--transport", transport,
                                       "--listen", zenoh], env=env, stderr=log)  # fmt: skip
        state = [*LEJON, "state", "--connect", zenoh, "--timeout", "5"]
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:  # until the daemon listens and its bridge has the brick
            up = subprocess.run(state, capture_output=True, text=True, env=env, timeout=30)
            if up.returncode == 0 and "rcx alive" in up.stdout:
                break
        else:
            raise AssertionError(f"the daemon never came up: {(tmp_path / 'daemon.log').read_text()[-2000:]}")
        send = [*LEJON, "send", "translate", "20", "--wait", "--connect", zenoh, "--timeout", "20"]
        sent = subprocess.run(send, capture_output=True, text=True, env=env, timeout=45)
        assert sent.returncode == 0, (sent.stderr, (tmp_path / "daemon.log").read_text()[-2000:])
        assert "finished" in sent.stdout
    finally:
        for proc in (daemon, fake):
            if proc is not None:
                proc.send_signal(signal.SIGINT)
                proc.wait(timeout=10)
