"""The bridge service: any `WheelDevice` on the bus in the simulated RCX's place (the contract is
`services/hardware/contract.py`).

One worker thread talks to the device, so the event loop never blocks on a link: reads come on
the clock's absolute deadlines, commands are written as they arrive (only the newest waiting one:
a command the link had no time for is stale by then), a KEEPALIVE now and then. The counts are
extended past the counter's wrap here, once for every device.
"""

from __future__ import annotations

import asyncio
import concurrent.futures
import logging
import math
import secrets
import time
from collections import OrderedDict, deque
from typing import Literal

from lejon_bus.bridge import Bus, Subscription
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Keys
from schemas.common import WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, MotorOutput, RcxEvent, SensorSample, TruthPose
from services.hardware.contract import (
    DEADMAN_TIME_BASES,
    GUARD_CM,
    KEEPALIVE_S,
    LINK_TIMEOUT_S,
    RCX_NAME,
    DeviceError,
    DeviceInfo,
    Reading,
    TrueRobot,
    WheelDevice,
    guard_ticks,
    unwrap,
)

log = logging.getLogger("lejon.bridge")

NAME = RCX_NAME
KEPT_READINGS = 32
"""Readings kept by seq: a command's `stop_after` counts from its sample's read."""
KEPT_CYCLES = 3000
"""Read times kept for the measurements: a minute at 50 samples a second (a daemon runs for days)."""

STOP_WATCH_S = 1.0
"""How long a wheel near its `stop_after` is watched at most (a wheel that never gets there)."""
ONE_WRITE_S = 0.005
"""A wheel whose brake is due this soon after its partner's is braked with it, in one write."""

_STOP = (MotorOutput("stop"), MotorOutput("stop"))


class BridgeService:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        profile: DriveParameters,
        device: WheelDevice,
        *,
        deadman_time_bases: int = DEADMAN_TIME_BASES,
        guard_cm: float = GUARD_CM,
        link_timeout_s: float = LINK_TIMEOUT_S,
        keepalive_s: float = KEEPALIVE_S,
    ) -> None:
        self.bus = bus
        self.keys = keys
        self.profile = profile
        self.device = device
        self.time_base_s = profile.time_base_ms / 1000.0
        self.deadman_time_bases = deadman_time_bases
        self.guard = guard_ticks(profile, guard_cm)
        self.link_timeout_s = link_timeout_s
        self.keepalive_s = keepalive_s
        self.epoch = secrets.randbelow(2**53 - 1) + 1
        """A fresh boot epoch per start: the steerer takes a restarted bridge's counts as new."""
        self.info: DeviceInfo | None = None
        self.task: asyncio.Task[None] | None = None
        self.seq = 0
        self.samples = 0
        """Samples published (seq − samples: ticks without one, a late or failed read)."""
        self.counts: tuple[int, int] | None = None
        self._readings: OrderedDict[int, Reading] = OrderedDict()
        self._last_command: MotorCommand | None = None
        self._pending: MotorCommand | None = None
        self._brake_due = math.inf
        """When the soonest timed brake is due (`time.monotonic`): the clock's read waits for it."""
        self._outputs: tuple[MotorCommand, list[MotorOutput], WheelPair, Reading] | None = None
        """The command applied last, its outputs as they are now (a timed stop changes them)."""
        self._wake = asyncio.Event()
        self._silent = 0
        self._armed = False
        self._t0 = time.monotonic()
        self._worker = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="lejon-bridge-device")
        self._motors: Subscription[MotorCommand] | None = None
        self._writer: asyncio.Task[None] | None = None
        self.cycle_s: deque[float] = deque(maxlen=KEPT_CYCLES)
        """Wall time of each recent tick's read (s), for the measurements."""

    def start(self) -> None:
        self._motors = self.bus.subscribe(self.keys.motors, MotorCommand)
        self.task = self.bus.loop.create_task(self._run(), name="bridge clock")

    async def _call(self, fn: object, *args: object) -> object:
        assert callable(fn)
        return await self.bus.loop.run_in_executor(self._worker, fn, *args)

    def _event(self, kind: Literal["deadman", "started", "stopped"], reason: str) -> None:
        self.bus.publish(self.keys.rcx_event, RcxEvent(kind, self.seq, reason))

    async def _run(self) -> None:
        try:
            info = await self._call(self.device.open, self.profile.ports)
        except (InvalidInput, DeviceError) as error:
            log.error("the device was refused: %s", error)
            self._event("stopped", f"refused: {error}")
            raise
        assert isinstance(info, DeviceInfo)
        self.info = info
        log.info("%s %r (firmware %s) on %s", info.kind, info.name, info.firmware, info.transport)
        self.bus.declare_token(self.keys.alive(NAME))
        self._writer = self.bus.loop.create_task(self._write(), name="bridge motors")
        self.bus.handle(self._motors_sub(), self._on_command, "bridge motors")
        self._event("started", f"{info.kind} {info.name} over {info.transport}")
        await self._clock()

    def _motors_sub(self) -> Subscription[MotorCommand]:
        assert self._motors is not None
        return self._motors

    def _on_command(self, command: MotorCommand) -> None:
        latest = self._last_command
        if latest is not None and command.seq < latest.seq:
            return  # older than one already applied
        self._last_command = command
        self._silent = 0
        self._armed = True
        self._pending = command
        self._wake.set()

    async def _write(self) -> None:
        while True:
            await self._wake.wait()
            self._wake.clear()
            command, self._pending = self._pending, None
            if command is None:
                continue
            try:
                await self._apply(command)
            except DeviceError as error:
                log.warning("motor command %d not written: %s", command.seq, error)

    async def _apply(self, command: MotorCommand) -> None:
        since = self._readings.get(command.seq)
        if since is None:  # a command for a sample this bridge never read (or long gone): brake
            since = next(reversed(self._readings.values()), None)
            if since is None:
                return
            command = MotorCommand(command.seq, _STOP, idle=True)
        limit = WheelPair(self.guard, self.guard)
        left, right = command.motors
        if command.stop_after is not None:
            stop = command.stop_after
            if self.profile.drive == "ddd":  # both motors, once the two counts add up to the sum
                total = stop.left + stop.right
                stop = WheelPair(total, total)
            if getattr(self.device, "limit_brakes", True):
                limit = WheelPair(min(stop.left, self.guard), min(stop.right, self.guard))
            # else the device coasts on past a limit: its limit stays the guard, the wheel is braked
            # on its tick from here (_stop_on_the_tick)
            if stop.left <= 0:
                left = MotorOutput("stop")
            if stop.right <= 0:
                right = MotorOutput("stop")
        self._outputs = (command, [left, right], limit, since)
        await self._call(self.device.apply, left, right, limit, since)
        if command.stop_after is not None and self.profile.drive == "dd":
            due = [
                w
                for w in (0, 1)
                if self._near((command.stop_after.left, command.stop_after.right)[w], command.motors[w])
            ]
            if due:
                self.bus.loop.create_task(self._stop_on_the_tick(command, due, since))

    def _near(self, ticks: int, output: MotorOutput) -> bool:
        """A driven wheel that may reach its stop within two time bases at its level's speed."""
        if output.mode not in ("forward", "backward"):
            return False
        p = self.profile
        level = min(max(output.power, p.power_min), p.power_max) - p.power_min
        return ticks <= 2.0 * max(p.velocity_vector[level], 1.0)

    async def _stop_on_the_tick(self, command: MotorCommand, wheels: list[int], since: Reading) -> None:
        """Brake each wheel in `wheels` on its `stop_after` tick where that comes before the next
        command could: a device whose limit coasts on (the NXT's runs its power down over 100 ms)
        stops on the tick then. A brake is timed at once from the wheel's speed between the last
        two reads and the motor's lag towards its level's speed, then reads follow as often as the link
        allows, each one timing the brake sooner where it finds the wheel ahead of the timing (half
        a read's round trip early, for the link), or braking at once past the tick. Bounded:
        STOP_WATCH_S; a newer command ends it."""
        assert command.stop_after is not None
        ticks = (command.stop_after.left, command.stop_after.right)
        loop = self.bus.loop
        until = loop.time() + STOP_WATCH_S
        one_way = (self.cycle_s[-1] / 2.0) if self.cycle_s else 0.0
        timers: dict[int, asyncio.TimerHandle] = {}
        dues: dict[int, float] = {}
        braked: set[int] = set()

        def brake_at(wheel: int, when: float) -> None:
            if wheel in timers:
                timers[wheel].cancel()
            dues[wheel] = when
            self._brake_due = min(dues[w] for w in dues if w not in braked)
            timers[wheel] = loop.call_later(max(0.0, when - time.monotonic()), brake, wheel)

        def brake(wheel: int) -> None:
            if wheel in braked:
                return
            soon = time.monotonic() + ONE_WRITE_S  # the other wheel too when it is as good as due
            both = [wheel] + [w for w in dues if w not in braked and w != wheel and dues[w] < soon]
            for w in both:
                braked.add(w)
                if w in timers:
                    timers[w].cancel()
            self._brake_due = min((dues[w] for w in dues if w not in braked), default=math.inf)
            loop.create_task(self._brake_one(command, both))

        recent = list(self._readings.values())[-2:]
        speeds = [0.0, 0.0]
        if len(recent) == 2 and recent[1].read_at > recent[0].read_at:
            span = recent[1].read_at - recent[0].read_at
            for wheel in wheels:
                counts = [(r.left, r.right)[wheel] for r in recent]
                speeds[wheel] = abs(counts[1] - counts[0]) / span
        for wheel in wheels:
            out = command.motors[wheel]
            if speeds[wheel] > 0:
                brake_at(wheel, since.read_at + self._arrival(ticks[wheel], out, speeds[wheel]) - one_way)
            else:  # from rest: it starts one way after the write that was just made
                brake_at(wheel, time.monotonic() + self._arrival(ticks[wheel], out, 0.0))
        last = since
        try:
            while set(wheels) - braked and loop.time() < until:
                if self._outputs is None or self._outputs[0] is not command or self._pending is not None:
                    return  # a newer command decides
                soonest = min((dues[w] for w in set(wheels) - braked if w in dues), default=math.inf)
                if soonest - time.monotonic() < 5.0 * one_way:  # a read now would hold the brake up
                    await asyncio.sleep(max(0.0, soonest - time.monotonic()) + 0.001)
                    continue
                reading = await self._call(self.device.read)
                assert isinstance(reading, Reading)
                one_way = max(0.0, time.monotonic() - reading.read_at)
                span = reading.read_at - last.read_at
                for wheel in set(wheels) - braked:
                    if wheel in braked:  # braked meanwhile, with the other wheel's brake: one write
                        continue
                    now = (reading.left, reading.right)[wheel]
                    left = ticks[wheel] - abs(now - (since.left, since.right)[wheel])
                    if left <= 0:
                        brake(wheel)
                    elif span >= 0.01:
                        speed = abs(now - (last.left, last.right)[wheel]) / span
                        arrival = self._arrival(left, command.motors[wheel], speed)
                        due = reading.read_at + arrival - one_way if speed > 0 else math.inf
                        if due < dues.get(wheel, math.inf):  # sooner than timed: a read only hastens
                            brake_at(wheel, due)
                if span >= 0.01:
                    last = reading
        finally:
            for wheel, timer in timers.items():
                if wheel not in braked and (self._outputs is None or self._outputs[0] is not command):
                    timer.cancel()
                    self._brake_due = math.inf

    def _arrival(self, ticks: int, output: MotorOutput, speed: float) -> float:
        """Seconds a wheel at `speed` (ticks/s) takes for `ticks` at `output`'s level: the level's
        speed V (the velocity vector) approached through the first-order lag τ of [control]
        motor_lag_ms, x(t) = V t − (V − v₀) τ (1 − e^(−t/τ)), solved by bisection (a wheel still
        speeding up gets there later than its speed now says, one slowing down sooner)."""
        p = self.profile
        level = min(max(output.power, p.power_min), p.power_max) - p.power_min
        top = max(p.velocity_vector[level], 1e-3) / self.time_base_s
        tau = p.control.motor_lag_ms / 1000.0
        low, high = 0.0, 1.0
        while top * high - (top - speed) * tau * (1.0 - math.exp(-high / tau)) < ticks and high < 60.0:
            high *= 2.0
        for _ in range(40):
            t = (low + high) / 2.0
            if top * t - (top - speed) * tau * (1.0 - math.exp(-t / tau)) < ticks:
                low = t
            else:
                high = t
        return (low + high) / 2.0

    async def _brake_one(self, command: MotorCommand, wheels: list[int]) -> None:
        if self._outputs is None or self._outputs[0] is not command:
            return
        _, outputs, limit, since = self._outputs
        for wheel in wheels:
            outputs[wheel] = MotorOutput("stop")
        await self._call(self.device.apply, outputs[0], outputs[1], limit, since)

    async def _clock(self) -> None:
        loop = self.bus.loop
        deadline = loop.time()
        last_ok = loop.time()
        next_keepalive = loop.time() + self.keepalive_s
        while True:
            deadline += self.time_base_s
            if loop.time() - deadline > self.time_base_s:  # a read overran: skip ticks, do not rush
                skipped = int((loop.time() - deadline) / self.time_base_s)
                self.seq += skipped
                deadline += skipped * self.time_base_s
            await asyncio.sleep(max(0.0, deadline - loop.time()))
            due = self._brake_due - time.monotonic()
            if 0.0 < due < 2.0 * (self.cycle_s[-1] if self.cycle_s else 0.0):  # a read now would hold a
                await asyncio.sleep(due + 0.001)  # timed brake up: read after it (the sample says when)
            self.seq += 1
            started = time.perf_counter()
            try:
                reading = await self._call(self.device.read)
            except DeviceError as error:
                if loop.time() - last_ok > self.link_timeout_s:
                    reason = f"link lost: no read for {self.link_timeout_s:g} s ({error})"
                    log.error("%s", reason)
                    self._event("stopped", reason)
                    raise
                log.warning("sample %d not read: %s", self.seq, error)
                continue
            assert isinstance(reading, Reading)
            self.cycle_s.append(time.perf_counter() - started)
            last_ok = loop.time()
            self._publish(reading)
            self._deadman()
            if loop.time() >= next_keepalive:
                next_keepalive = loop.time() + self.keepalive_s
                try:
                    await self._call(self.device.keep_alive)
                except DeviceError as error:
                    log.warning("keep-alive not answered: %s", error)

    def _publish(self, reading: Reading) -> None:
        assert self.info is not None
        top = self.profile.counter_max
        if self.counts is None:
            counts = (reading.left, reading.right)
        else:
            counts = (unwrap(self.counts[0], reading.left, top), unwrap(self.counts[1], reading.right, top))
        self.counts = counts
        self._readings[self.seq] = reading
        while len(self._readings) > KEPT_READINGS:
            self._readings.popitem(last=False)
        now = time.monotonic()
        sample = SensorSample(
            self.seq,
            round((reading.read_at - self._t0) * 1000.0, 3),
            counts[0],
            counts[1],
            self.epoch,
            read_at_ms=reading.wall_ms,
            age_ms=round(max(0.0, now - reading.read_at) * 1000.0, 3),
        )
        self.bus.publish(self.keys.sensors, sample)
        self.samples += 1
        if isinstance(self.device, TrueRobot):
            time_ms, pose = self.device.true_pose()
            self.bus.publish(self.keys.truth, TruthPose(self.seq, time_ms, pose))

    def _deadman(self) -> None:
        self._silent += 1
        if self._armed and self._silent == self.deadman_time_bases:
            reason = f"no motor command for {self.deadman_time_bases} time bases: motors braked"
            log.warning("deadman: %s", reason)
            self._pending = MotorCommand(self.seq, _STOP, idle=True)
            self._wake.set()
            self._event("deadman", reason)

    async def shutdown(self, reason: str) -> None:
        """Stop the clock, brake, close the link; say so on `rcx/event`."""
        for task in (self.task, self._writer):
            if task is not None:
                task.cancel()
                await asyncio.gather(task, return_exceptions=True)
        if self.info is not None:
            last = next(reversed(self._readings.values()), None)
            try:
                if last is not None:
                    await self._call(self.device.apply, *_STOP, WheelPair(0, 0), last)
            except DeviceError as error:
                log.warning("motors not braked at shutdown: %s", error)
            self._event("stopped", reason)
        try:
            await self._call(self.device.close)
        finally:
            self._worker.shutdown(wait=False)
