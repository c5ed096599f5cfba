"""A fault soak: clients submit, retry, cancel and send bad input while the services are killed.

A zenoh router process, and `lejon run` processes for the drive-model (with a journal), the
steerer and the rcx-sim, each a client of the router (deploy/zenoh/client.json5). Several async
clients send COMMANDS requests in all: new paths of tiny figures, retries of ids already used,
cancels, status queries and out-of-range figures, with random pauses. Meanwhile a chaos task kills
one of the three services with SIGKILL at random times and starts it again, RESTARTS times. At
the end it lets the queue run empty (at most DRAIN_S; in realtime the clients queue faster than the
robot drives, so `cancel --all` ends the rest), then it checks and prints:

- every accepted figure has exactly one terminal event (from `drive/status` of every accepted id,
  and no terminal event seen twice on the bus by a watcher);
- no figure started twice (the watcher's `started` events);
- every request was answered (a request without an answer is retried until the daemon is back);
- every restart recovered (its liveliness token back) within RECOVERY_S;
- the drive-model's memory (RSS) 2 s into its longest life and at its end (the history of ended
  paths grows until its bound, 10,000 paths).

    .venv/bin/python benchmarks/soak.py [--commands 10000] [--restarts 30] [--clients 4]
                                        [--mode lockstep|realtime] [--seed 0] [--json]
    .venv/bin/python benchmarks/soak.py --stateful 2000 [--stateful-steps 200] [--seed 0]

`--stateful N` runs, instead of the processes, the drive-model core's state machine
(tests/drive_model/test_drive_model_stateful.py: the same invariants, checked after every step of random
paths, steerer messages, faults and restarts) for N random examples.

Exit 0 when every check holds, 1 otherwise.
"""

from __future__ import annotations

import argparse
import asyncio
import collections
import contextlib
import json
import os
import random
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from functools import partial
from pathlib import Path
from typing import Any

from lejon_bus.bridge import Bus
from lejon_bus.client import ClientError, LejonClient, NoDaemon, Refused
from lejon_bus.keys import Keys
from lejon_bus.net import free_endpoint
from lejon_bus.session import BusOptions
from schemas.drive import TERMINAL_EVENTS, MotionEvent
from schemas.figures import Figure, Rotate, Translate

ROOT = Path(__file__).resolve().parents[1]
CLIENT_CONFIG = ROOT / "deploy" / "zenoh" / "client.json5"
SERVICES = ("drive-model", "steerer", "rcx-sim")
RECOVERY_S = 10.0
DRAIN_S = 30.0
"""At the end, how long the queue may take to run empty before `cancel --all` ends the rest."""
ANSWER_S = 60.0
"""A request unanswered (the drive-model down) is retried for this long before it counts as lost."""
ROBOT = "soak"


def rss_mb(pid: int) -> float:
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return float("nan")


@dataclass
class Tally:
    commands: int = 0
    accepted: dict[str, int] = field(default_factory=dict)
    """Accepted id → its figure count."""
    figures: dict[str, list[Figure]] = field(default_factory=dict)
    retries: int = 0
    cancels: int = 0
    refused: collections.Counter[str] = field(default_factory=collections.Counter)
    statuses: int = 0
    unanswered: int = 0
    retried_requests: int = 0
    restarts: collections.Counter[str] = field(default_factory=collections.Counter)
    recovery_s: list[float] = field(default_factory=list)
    unrecovered: list[str] = field(default_factory=list)
    rss_by_pid: dict[int, list[float]] = field(default_factory=dict)
    cancelled_at_end: int = 0


class Services:
    def __init__(self, endpoint: str, mode: str, state_dir: Path, logs: Path, seed: int) -> None:
        self.endpoint, self.mode, self.state_dir, self.logs, self.seed = endpoint, mode, state_dir, logs, seed
        self.procs: dict[str, subprocess.Popen[bytes]] = {}
        self.router: subprocess.Popen[bytes] | None = None

    def start_router(self) -> None:
        code = (
            "import json, signal, zenoh\n"
            "c = zenoh.Config()\n"
            "c.insert_json5('mode', '\"router\"')\n"
            f"c.insert_json5('listen/endpoints', json.dumps([{self.endpoint!r}]))\n"
            "c.insert_json5('scouting/multicast/enabled', 'false')\n"
            "c.insert_json5('transport/link/tx/lease', '2000')\n"
            "with zenoh.open(c):\n"
            "    signal.sigwait({signal.SIGTERM, signal.SIGINT})\n"
        )
        self.router = subprocess.Popen([sys.executable, "-c", code], cwd=ROOT)

    def start(self, name: str) -> None:
        args = [
            sys.executable, "-m", "services.cli.main", "run", "--services", name, "--robot", ROBOT,
            "--mode", self.mode, "--seed", str(self.seed), "--lockstep-timeout", "1",
            "--zenoh-config", str(CLIENT_CONFIG), "--connect", self.endpoint,
            "--state-dir", str(self.state_dir), "--log-level", "WARNING",
        ]  # fmt: skip
        with (self.logs / f"{name}.log").open("ab") as out:
            self.procs[name] = subprocess.Popen(args, cwd=ROOT, stdout=out, stderr=subprocess.STDOUT)

    def stop(self) -> None:
        for proc in [*self.procs.values(), *([self.router] if self.router else [])]:
            if proc.poll() is None:
                proc.send_signal(signal.SIGTERM)
        for proc in [*self.procs.values(), *([self.router] if self.router else [])]:
            try:
                proc.wait(5)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait(5)


async def alive(bus: Bus, keys: Keys, name: str, timeout: float) -> bool:
    watch = bus.watch_alive(keys.alive(name))
    try:
        async with asyncio.timeout(timeout):
            while not (await watch.get(timeout)).alive:
                pass
        return True
    except TimeoutError:
        return False
    finally:
        await watch.close()


async def answered(make: Any, tally: Tally) -> Any:
    """Run a request until the daemon answers it (a restart in between is retried, bounded)."""
    deadline = time.monotonic() + ANSWER_S
    first = True
    while True:
        try:
            return await make()
        except NoDaemon:
            if time.monotonic() > deadline:
                tally.unanswered += 1
                return None
            if first:
                tally.retried_requests += 1
                first = False
            await asyncio.sleep(0.2)


async def client_loop(
    k: int, client: LejonClient, rng: random.Random, budget: list[int], tally: Tally
) -> None:
    mine: list[str] = []
    n = 0
    while budget[0] > 0:
        budget[0] -= 1
        tally.commands += 1
        roll = rng.random()
        try:
            if roll < 0.5 or not mine:
                n += 1
                cid = f"c{k}-{n}"
                figures: list[Figure] = [
                    rng.choice(
                        [
                            Translate(rng.choice([1.0, -1.0, 2.0])),
                            Rotate(rng.choice([9.0, -9.0])),
                            Rotate(rng.choice([5.0, -5.0])),  # small: a later one may stand (no motion)
                        ]
                    )
                    for _ in range(rng.randint(1, 3))
                ]
                tally.figures[cid] = figures
                handle = await answered(partial(client.submit, figures, cid), tally)
                if handle is not None:
                    tally.accepted[cid] = handle.accepted.figure_count
                    mine.append(cid)
            elif roll < 0.7:
                cid = rng.choice(mine)
                tally.retries += 1
                await answered(partial(client.submit, tally.figures[cid], cid), tally)
            elif roll < 0.8:
                cid = rng.choice(mine)
                tally.cancels += 1
                with contextlib.suppress(Refused):  # it had ended already
                    await answered(partial(client.cancel, cid), tally)
            elif roll < 0.9:
                tally.statuses += 1
                await answered(partial(client.status, rng.choice(mine)), tally)
            else:
                try:
                    await answered(partial(client.submit, [Translate(1e20)], f"bad-{k}-{n}"), tally)
                    raise AssertionError("an out-of-range figure was accepted")
                except Refused as error:
                    tally.refused[error.field] += 1
        except Refused as error:
            tally.refused[error.field] += 1
        except ClientError:
            tally.unanswered += 1
        if rng.random() < 0.1:
            await asyncio.sleep(rng.uniform(0.0, 0.05))


async def chaos(
    services: Services, bus: Bus, keys: Keys, commands: int, restarts: int, rng: random.Random, tally: Tally
) -> None:
    """RESTARTS kills spread over the commands (at a random point of each share), each followed by a
    start of the same service; its recovery is the time until its liveliness token is back."""
    for i in range(restarts):
        due = (i + rng.uniform(0.2, 1.0)) * commands / restarts
        while tally.commands < due and tally.commands < commands:
            await asyncio.sleep(0.01)
        name = rng.choice(SERVICES)
        proc = services.procs[name]
        if proc.poll() is None:
            proc.kill()
        await asyncio.to_thread(proc.wait, 5)
        start = time.monotonic()
        back = asyncio.create_task(alive(bus, keys, name, RECOVERY_S))
        await asyncio.sleep(0)  # the watch is declared before the process starts
        services.start(name)
        if await back:
            tally.recovery_s.append(time.monotonic() - start)
        else:
            tally.unrecovered.append(name)
        tally.restarts[name] += 1


async def drain(services: Services, checker: LejonClient, tally: Tally, seconds: float) -> bool:
    """Until the drive-model is IDLE with nothing queued (a service that died by itself, e.g. by a
    lockstep timeout after the last kill, is started again)."""
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        for name, proc in services.procs.items():
            if proc.poll() is not None:
                services.start(name)
        state = await answered(checker.state, tally)
        if state is not None and state.state == "IDLE" and state.queued_figures == 0:
            return True
        await asyncio.sleep(0.2)
    return False


async def sample_rss(services: Services, tally: Tally) -> None:
    """The drive-model's RSS every 0.5 s, by process (a restart is a new process)."""
    while True:
        proc = services.procs.get("drive-model")
        if proc is not None and proc.poll() is None:
            tally.rss_by_pid.setdefault(proc.pid, []).append(rss_mb(proc.pid))
        await asyncio.sleep(0.5)


async def soak(args: argparse.Namespace) -> dict[str, Any]:
    tally = Tally()
    endpoint = free_endpoint()
    keys = Keys(ROBOT)
    with tempfile.TemporaryDirectory(prefix="lejon-soak-") as tmp:
        services = Services(endpoint, args.mode, Path(tmp) / "state", Path(tmp), args.seed)
        services.start_router()
        options = BusOptions.for_client(config_file=CLIENT_CONFIG, connect=(endpoint,))
        started = time.monotonic()
        try:
            async with Bus(options) as bus:
                watch = bus.subscribe(keys.events, MotionEvent, capacity=1 << 16)
                seen: collections.Counter[tuple[str, int, str]] = collections.Counter()

                async def watcher() -> None:
                    async for event in watch:
                        kind = "terminal" if event.kind in TERMINAL_EVENTS else event.kind
                        seen[(event.command_id, event.figure_index, kind)] += 1

                watching = asyncio.create_task(watcher())
                ups = [asyncio.create_task(alive(bus, keys, name, 30.0)) for name in SERVICES]
                for name in SERVICES:
                    services.start(name)
                assert all(await asyncio.gather(*ups)), "the services did not come up"
                budget = [args.commands]
                async with contextlib.AsyncExitStack() as stack:
                    clients = [
                        await stack.enter_async_context(LejonClient(ROBOT, options, timeout=2.0))
                        for _ in range(args.clients)
                    ]
                    sampler = asyncio.create_task(sample_rss(services, tally))
                    chaos_rng = random.Random(args.seed + 1)
                    chaos_task = asyncio.create_task(
                        chaos(services, bus, keys, args.commands, args.restarts, chaos_rng, tally)
                    )
                    rngs = [random.Random(args.seed * 100 + k) for k in range(len(clients))]
                    await asyncio.gather(
                        *(client_loop(k, c, rngs[k], budget, tally) for k, c in enumerate(clients))
                    )
                    await chaos_task
                    for name, proc in services.procs.items():  # died by itself (a lockstep timeout)?
                        if proc.poll() is not None:
                            services.start(name)
                    for name in SERVICES:  # everything up again before the final account
                        if not await alive(bus, keys, name, RECOVERY_S):
                            tally.unrecovered.append(f"{name} at the end")
                    checker = clients[0]
                    drained = await drain(services, checker, tally, DRAIN_S)
                    if not drained:  # realtime: more figures queued than the robot drives in DRAIN_S
                        state = await answered(checker.state, tally)
                        tally.cancelled_at_end = state.queued_figures if state is not None else 0
                        await answered(partial(checker.cancel, all=True), tally)
                        await drain(services, checker, tally, DRAIN_S)
                    wrong: list[str] = []
                    for cid, count in tally.accepted.items():
                        status = await answered(partial(checker.status, cid), tally)
                        if status is None or status.status != "ended" or len(status.terminal) != count:
                            wrong.append(f"{cid}: {status.status if status else 'no answer'}")
                    sampler.cancel()
                await asyncio.sleep(0.2)
                watching.cancel()
        finally:
            services.stop()
    doubled = sorted(k for k, n in seen.items() if n > 1 and k[2] in ("terminal", "started"))
    figures = sum(tally.accepted.values())
    longest = max(tally.rss_by_pid.values(), key=len, default=[])[4:]  # after 2 s of start-up
    return {
        "mode": args.mode,
        "commands": tally.commands,
        "clients": args.clients,
        "seconds": round(time.monotonic() - started, 1),
        "accepted_paths": len(tally.accepted),
        "accepted_figures": figures,
        "retries": tally.retries,
        "cancels": tally.cancels,
        "statuses": tally.statuses,
        "refused": dict(tally.refused),
        "requests_retried_over_a_restart": tally.retried_requests,
        "unanswered": tally.unanswered,
        "figures_cancelled_at_the_end": tally.cancelled_at_end,
        "restarts": dict(tally.restarts),
        "restarts_total": sum(tally.restarts.values()),
        "unrecovered": tally.unrecovered,
        "recovery_s_max": round(max(tally.recovery_s, default=0.0), 2),
        "recovery_s_median": round(sorted(tally.recovery_s)[len(tally.recovery_s) // 2], 2)
        if tally.recovery_s
        else 0.0,
        "paths_without_exactly_one_terminal_per_figure": len(wrong),
        "examples": wrong[:5],
        "events_seen_twice": len(doubled),
        "drive_model_rss_mb_longest_life": [round(r, 1) for r in (longest[0], longest[-1])]
        if longest
        else [],
        "drive_model_longest_life_s": len(longest) / 2.0 + 2.0,
        "ok": not wrong and not doubled and tally.unanswered == 0 and not tally.unrecovered,
    }


def stateful(examples: int, steps: int, seed: int) -> int:
    """The invariants by machine, long: random examples (not derandomised), each `steps` steps."""
    env = {
        **os.environ,
        "LEJON_STATEFUL_EXAMPLES": str(examples),
        "LEJON_STATEFUL_STEPS": str(steps),
    }
    test = ROOT / "tests" / "test_drive_model_stateful.py"
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", str(test)]
    command += [f"--hypothesis-seed={seed}"]
    print(f"drive-model state machine: {examples} examples of {steps} steps, seed {seed}", flush=True)
    return subprocess.run(command, cwd=ROOT, env=env, check=False).returncode


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commands", type=int, default=10_000)
    parser.add_argument("--restarts", type=int, default=30)
    parser.add_argument("--clients", type=int, default=4)
    parser.add_argument("--mode", choices=["lockstep", "realtime"], default="lockstep")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", action="store_true")
    parser.add_argument(
        "--stateful",
        type=int,
        default=0,
        metavar="N",
        help="instead: the drive-model core's state machine "
        "(tests/drive_model/test_drive_model_stateful.py), N random examples",
    )
    parser.add_argument("--stateful-steps", type=int, default=200, metavar="S", help="steps per example")
    args = parser.parse_args()
    if args.stateful:
        return stateful(args.stateful, args.stateful_steps, args.seed)
    result = asyncio.run(soak(args))
    if args.json:
        print(json.dumps(result))
    else:
        for key, value in result.items():
            print(f"{key:48} {value}")
    return 0 if result["ok"] else 1


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
