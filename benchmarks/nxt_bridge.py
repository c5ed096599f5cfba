"""The NXT bridge against the fake brick, with each transport's latency (prints, asserts nothing).

    .venv/bin/python benchmarks/nxt_bridge.py cycle [SECONDS]     # cycle time per transport
    .venv/bin/python benchmarks/nxt_bridge.py accuracy usb|bluetooth [SEEDS]
    .venv/bin/python benchmarks/nxt_bridge.py stop [usb|bluetooth]  # after kill -9 and a cut link

cycle: the fake brick in its own process (`lejon fake-device nxt`), the bridge here answered at
every sample with full power forward, as mid-figure: the read's round trip, the writes, the whole
cycle (median, p99), this process's CPU per cycle, samples dropped (ticks without a sample).
accuracy: TRANSLATE and ROTATE at every size of `lejon eval`, full power, through the whole
navigator on the bus and the fake brick in process, beside `lejon eval`'s in-process figures on
the same seeds and on POPULATION robots: mean |true end − commanded| (cm, °). The same seed is
the same robot (motors, wheels, axle) but not the same slip: the fake brick steps its physics
every 1 ms, so its wheels draw other noise than the batch's 2 ms steps; the population's mean is
what a robot of the profile makes in process, the reference without the few seeds' luck. stop: `lejon
run` processes at full speed on a TRANSLATE of 400 cm, then kill -9 of the bridge, of the
steerer, or the link cut: how far the fake brick's robot goes on (cm).
"""

from __future__ import annotations

import asyncio
import math
import os
import signal
import statistics
import subprocess
import sys
import time
from typing import Any

from lejon_bus.bridge import Bus
from lejon_bus.client import LejonClient
from lejon_bus.keys import Keys
from lejon_bus.profile import load_profile
from lejon_bus.session import BusOptions
from schemas.figures import Figure, Rotate, Translate
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, MotorOutput, SensorSample
from services.drive_model.service import DriveModelService
from services.evaluation.run import evaluate
from services.hardware.nxt.bridge import FakeNxt, with_time_base
from services.hardware.nxt.device import NxtDevice, Transport
from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick
from services.hardware.service import BridgeService
from services.steerer.service import SteererService

LEJON = [sys.executable, "-m", "services.cli.main"]


def free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def load() -> str:
    with open("/proc/loadavg") as f:
        return " ".join(f.read().split()[:3])


def pct(values: list[float], q: float) -> float:
    ordered = sorted(values)
    return ordered[min(len(ordered) - 1, int(q * len(ordered)))]


def fake_process(latency: str) -> tuple[subprocess.Popen[str], str, str]:
    """`lejon fake-device nxt` in its own process: (it, socket transport, devfile transport)."""
    port = free_port()
    args = [*LEJON, "fake-device", "nxt", "--latency", latency, "--listen", f"127.0.0.1:{port}", "--devfile"]
    proc = subprocess.Popen(args, stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None
    lines = [proc.stdout.readline(), proc.stdout.readline()]
    return proc, lines[0].split("--transport ")[1].strip(), lines[1].split("--transport ")[1].strip()


async def cycle(seconds: float) -> None:
    print(f"load {load()}")
    print(
        "transport  latency    tb ms  read med/p99  writes med/p99  cycle med/p99 ms  "
        "CPU ms/cycle  dropped  writes/cycle"
    )
    for latency, link, base in [("usb", "socket", 50), ("usb", "devfile", 50), ("bluetooth", "devfile", 100),
                                ("bluetooth", "devfile", 150), ("bluetooth", "devfile", 200)]:  # fmt: skip
        proc, sock, dev = fake_process(latency)
        try:
            profile = with_time_base(load_profile("nxt"), base)
            device = NxtDevice(Transport.parse(sock if link == "socket" else dev))
            applies: list[float] = []
            apply = device.apply

            def timed(*args: Any, apply: Any = apply, applies: list[float] = applies) -> None:
                t = time.perf_counter()
                apply(*args)
                applies.append(time.perf_counter() - t)

            device.apply = timed  # type: ignore[method-assign]
            bus = await Bus.open(BusOptions.for_daemon(listen=(f"tcp/127.0.0.1:{free_port()}",)))
            keys = Keys("bench")
            bridge = BridgeService(bus, keys, profile, device)
            samples = bus.subscribe(keys.sensors, SensorSample)
            bridge.start()
            first = await samples.get(10.0)
            cpu0, n0, seq0 = time.process_time(), bridge.samples, first.seq
            end = time.monotonic() + seconds
            while time.monotonic() < end:
                sample = await samples.get(5.0)
                go = MotorOutput("forward", 100)
                bus.publish(keys.motors, MotorCommand(sample.seq, (go, go)))
            cpu = time.process_time() - cpu0
            cycles = bridge.samples - n0
            dropped = (bridge.seq - seq0) - cycles
            reads = [1000 * c for c in list(bridge.cycle_s)[-cycles:]]
            writes = [1000 * a for a in applies[-cycles:]]
            whole = [r + w for r, w in zip(reads, writes, strict=False)]
            wpc = device.writes / max(1, device.reads)
            print(
                f"{link:9}  {latency:9}  {base:5}  {statistics.median(reads):5.1f}/{pct(reads, 0.99):5.1f}  "
                f"{statistics.median(writes):6.1f}/{pct(writes, 0.99):5.1f}  "
                f"{statistics.median(whole):7.1f}/{pct(whole, 0.99):6.1f}    "
                f"{1000 * cpu / max(1, cycles):8.2f}  {dropped:3d} of {cycles + dropped:4d}  {wpc:5.2f}"
            )
            await bridge.shutdown("bench over")
            await bus.close()
        finally:
            proc.send_signal(signal.SIGINT)
            proc.wait(timeout=5)


POPULATION = 600
"""Robots of the in-process reference population (seeds 0..599; a second or two in the batch)."""


async def drive(
    profile: DriveParameters,
    figures: list[Figure],
    seed: int,
    latency: str,
) -> tuple[float, float, float]:
    """One path through the whole navigator and a fake brick in process: the true end pose."""
    brick = FakeBrick(profile, LATENCIES[latency], seed=seed)
    bus = await Bus.open(BusOptions.for_daemon(listen=(f"tcp/127.0.0.1:{free_port()}",)))
    keys = Keys("acc")
    bridge = BridgeService(
        bus,
        keys,
        profile,
        FakeNxt.serve(brick, "devfile" if latency == "bluetooth" else "socket"),
    )
    services = [bridge, SteererService(bus, keys, profile), DriveModelService(bus, keys, profile)]
    for service in services:
        service.start()
    try:
        async with LejonClient("acc", bus=bus) as client:
            handle = await client.submit(figures, "acc")
            ends = await handle.finished(timeout=120.0)
            assert all(e.kind == "finished" for e in ends), ends
            await asyncio.sleep(0.3)
            _, pose = brick.true_pose()
            return pose.x_cm, pose.y_cm, pose.theta_deg
    finally:
        for service in reversed(services):
            await service.shutdown("over")
        await bus.close()


async def accuracy(latency: str, seeds: int) -> None:
    print(f"load {load()}; {latency}, {seeds} seeds, full power")
    nominal = load_profile("nxt")
    profile = with_time_base(nominal, 50 if latency == "usb" else 200)
    same, population = (
        evaluate(profile, controllers=["lejon"], figures=["translate", "rotate"], powers=[100], runs=n)
        for n in (seeds, POPULATION)
    )
    print(f"figure     size   in process: same seeds, {POPULATION} robots   through the bridge   ratios")
    for row, whole in zip(same.rows, population.rows, strict=True):
        errors = []
        for seed in range(seeds):
            figure: Figure = Translate(row.size, 100) if row.figure == "translate" else Rotate(row.size, 100)
            x, y, theta = await drive(profile, [figure], seed, latency)
            if row.figure == "translate":
                errors.append(math.hypot(x - row.size, y))
            else:
                errors.append(abs((theta - row.size + 180.0) % 360.0 - 180.0))
        translate = row.figure == "translate"
        inside = row.truth_error.position_cm if translate else row.truth_error.heading_deg
        expected = whole.truth_error.position_cm if translate else whole.truth_error.heading_deg
        bridged = statistics.mean(errors)
        sem = statistics.stdev(errors) / math.sqrt(len(errors)) if len(errors) > 1 else 0.0
        unit = "cm" if translate else "°"
        print(
            f"{row.figure:9} {row.size:5.0f}   {inside:7.2f} {unit:2} {expected:7.2f} {unit:2}   "
            f"{bridged:7.2f} {unit:2} ± {sem:4.2f}   {bridged / max(inside, 1e-9):5.2f} "
            f"{bridged / max(expected, 1e-9):5.2f}"
        )
    print(f"load {load()}")


def stop(latency: str) -> None:
    print(f"load {load()}; {latency} latency, TRANSLATE 400 cm at full power")
    for victim in ("bridge", "steerer", "link"):
        profile = load_profile("nxt")
        brick = FakeBrick(profile, LATENCIES[latency], seed=1)
        host, port = brick.serve_socket()
        zenoh = f"tcp/127.0.0.1:{free_port()}"
        state = f"/tmp/nxt-bridge-bench-{os.getpid()}"
        common = ["--robot", "stop", "--state-dir", state, "--log-level", "WARNING"]
        transport = f"socket:{host}:{port}"
        bridge = subprocess.Popen([*LEJON, "run", "--services", "rcx-sim", "--hardware", "nxt", "--transport",
                                   transport, "--time-base", "50", "--listen", zenoh, *common])  # fmt: skip
        above = subprocess.Popen([*LEJON, "run", "--services", "drive-model,steerer", "--profile", "nxt",
                                  "--connect", zenoh, *common])  # fmt: skip
        try:
            for _ in range(60):  # until the drive-model answers and the bridge holds its token
                state = subprocess.run([*LEJON, "state", "--robot", "stop", "--connect", zenoh],
                                       capture_output=True, text=True)  # fmt: skip
                if state.returncode == 0 and "rcx alive" in state.stdout:
                    break
                time.sleep(0.5)
            # a first figure warms the steerer (its first driven sample compiles the controller's
            # step, longer than the bridge's deadman in another process: that figure stalls)
            warm = [*LEJON, "send", "translate", "5", "--wait", "--robot", "stop", "--connect", zenoh]
            subprocess.run(warm, stdout=subprocess.DEVNULL, timeout=60)
            subprocess.run(warm, stdout=subprocess.DEVNULL, timeout=60)
            send = [*LEJON, "send", "translate", "400", "--power", "100", "--robot", "stop"]
            send += ["--connect", zenoh]
            sender = subprocess.Popen(send, stdout=subprocess.DEVNULL)
            _, before = brick.true_pose()
            deadline = time.monotonic() + 15
            while time.monotonic() < deadline:  # until at full speed: 10 cm in 0.25 s
                time.sleep(0.25)
                _, now = brick.true_pose()
                if now.x_cm - before.x_cm > 10.0 and now.x_cm > 60.0:
                    break
                before = now
            _, at = brick.true_pose()
            if victim == "link":
                brick.cut()
            else:
                (bridge if victim == "bridge" else above).send_signal(signal.SIGKILL)
            end = at
            for _ in range(30):
                time.sleep(0.1)
                _, now = brick.true_pose()
                if abs(now.x_cm - end.x_cm) < 0.01:
                    break
                end = now
            print(f"{victim:8}: killed at x {at.x_cm:6.1f} cm, at rest at {end.x_cm:6.1f} cm: on "
                  f"{end.x_cm - at.x_cm:5.2f} cm")  # fmt: skip
            sender.kill()
        finally:
            for proc in (bridge, above):
                if proc.poll() is None:
                    proc.send_signal(signal.SIGKILL)
                proc.wait(timeout=5)
            brick.close()


def main() -> None:
    what = sys.argv[1] if len(sys.argv) > 1 else "cycle"
    if what == "cycle":
        asyncio.run(cycle(float(sys.argv[2]) if len(sys.argv) > 2 else 8.0))
    elif what == "accuracy":
        asyncio.run(
            accuracy(
                sys.argv[2] if len(sys.argv) > 2 else "usb", int(sys.argv[3]) if len(sys.argv) > 3 else 2
            )
        )
    else:
        stop(sys.argv[2] if len(sys.argv) > 2 else "usb")


if __name__ == "__main__":
    main()
