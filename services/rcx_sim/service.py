"""The rcx-sim service: the simulated RCX on the bus. It owns the clock, as the RCX did.

Every step it publishes a SensorSample on `rcx/sensors` and the ground truth on `rcx/truth`.

- lockstep: it does not step past sample k before it has the non-idle MotorCommand of seq k. An
  idle answer ("no figure moving") is waited on without a timeout, as is the very first sample;
  once a figure moves, a missing command fails loudly after `lockstep_timeout_s`: motors stopped,
  RcxEvent `lockstep-timeout`, an error log, and `LockstepTimeout` raised (exit non-zero).
  When a steerer appears it republishes the sample it waits on, so start-up order does not matter.
- realtime: it steps on the wall clock (absolute deadlines, no drift) with the latest command,
  late or not, as on hardware. A deadman brakes the motors (stop, never float: a robot that lost
  its steerer must not coast on) when no command came for DEADMAN_TIME_BASES time bases, and says
  so once per outage in an RcxEvent `deadman`.
"""

from __future__ import annotations

import asyncio
import logging
import random
import secrets
from typing import Literal

import msgspec

from lejon_bus.bridge import Bus, PresenceChange, Subscription
from lejon_bus.errors import InvalidInput
from lejon_bus.keys import Keys
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, MotorOutput, RcxEvent, RcxFault, SensorSample
from services.estop.guard import EStopGuard
from services.rcx_sim.core import RcxSimCore

log = logging.getLogger("lejon.rcx-sim")

NAME = "rcx-sim"
Mode = Literal["realtime", "lockstep"]
DEADMAN_TIME_BASES = 1
"""The first time base without a motor command brakes (it was 5: the robot ran 30.6–32.5 cm after its
link was cut at DIDI's top speed; with 1, 9.6–9.7 cm, benchmarks/stop_on_supervisor_loss.py). A
command is the answer to the sample of the time base before, so one missing is a lost link or
a steerer late by a whole time base: either way the robot should not drive on blind. The cost: a
steerer that misses a time base (a stalled loop) brakes the robot for that time base, and the
figure goes on from there with the next command."""
LOCKSTEP_TIMEOUT_S = 5.0

_FLOAT = (MotorOutput("float"), MotorOutput("float"))
_STOP = (MotorOutput("stop"), MotorOutput("stop"))


class LockstepTimeout(RuntimeError):
    """No motor command for a moving figure's sample within the lockstep timeout."""


class RcxSimService:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        profile: DriveParameters,
        mode: Mode = "realtime",
        seed: int = 0,
        noise: bool = True,
        lockstep_timeout_s: float = LOCKSTEP_TIMEOUT_S,
        phase_s: float = 0.0,
        stream: int = 0,
        deadman_time_bases: int = DEADMAN_TIME_BASES,
    ) -> None:
        self.bus = bus
        self.keys = keys
        self.profile = profile
        self.mode = mode
        epoch = secrets.randbelow(2**53 - 1) + 1
        self.core = RcxSimCore(profile, seed=seed, noise=noise, epoch=epoch, stream=stream)
        """A fresh boot epoch per start: a steerer tells a restarted simulator from stale samples."""
        self.lockstep_timeout_s = lockstep_timeout_s
        self.deadman_time_bases = deadman_time_bases
        self.time_base_s = profile.time_base_ms / 1000.0
        self.phase_s = phase_s
        """realtime: the clock's first step comes this much later than one time base (a fleet
        spreads its robots' clocks over the time base instead of stepping them all at once)."""
        self.sample: SensorSample | None = None
        self._faults = random.Random(seed)
        """Which samples an injected `drop` drops: the same for the same seed."""
        self.task: asyncio.Task[None] | None = None
        self._motors: Subscription[MotorCommand] | None = None
        self.estop = EStopGuard(bus, keys, "rcx")
        """realtime: while stopped every time base brakes, whatever the steerer commands."""

    def start(self) -> None:
        self._motors = self.bus.subscribe(self.keys.motors, MotorCommand)
        self.bus.handle(self.bus.subscribe(self.keys.fault, RcxFault), self._on_fault, "rcx-sim faults")
        steerers = self.bus.watch_alive(self.keys.alive("steerer"))
        self.bus.handle(steerers, self._on_steerer, "rcx-sim presence")
        self.estop.start()
        self.bus.declare_token(self.keys.alive(NAME))
        run = self._lockstep() if self.mode == "lockstep" else self._realtime()
        # its own task, watched by the daemon (a lockstep timeout is the robot's failure: `Running.failed`)
        self.task = self.bus.loop.create_task(run, name="rcx-sim clock")
        log.info("rcx-sim up for robot %s (%s)", self.keys.robot, self.mode)

    def _on_steerer(self, change: PresenceChange) -> None:
        if change.alive and self.sample is not None and self.mode == "lockstep":
            self.bus.publish(self.keys.sensors, self.sample)  # the sample it waits on, for a new steerer

    def _on_fault(self, fault: RcxFault) -> None:
        log.warning("fault injected: %s", fault)
        self.core.fault = fault
        self._event("fault", msgspec.json.encode(fault).decode())  # what `lejon fault` waits for

    def _publish(self, sample: SensorSample) -> None:
        self.sample = sample
        if self.mode == "lockstep" or self._faults.random() >= self.core.fault.drop:
            self.bus.publish(self.keys.sensors, sample)
        self.bus.publish(self.keys.truth, self.core.truth())

    def _event(
        self, kind: Literal["deadman", "lockstep-timeout", "started", "stopped", "fault"], reason: str
    ) -> None:
        seq = self.sample.seq if self.sample is not None else 0
        self.bus.publish(self.keys.rcx_event, RcxEvent(kind, seq, reason))

    async def _lockstep(self) -> None:
        assert self._motors is not None
        self._event("started", "lockstep")
        self._publish(self.core.sample())
        moving = False
        while True:
            assert self.sample is not None
            command = await self._command_for(self.sample.seq, timed=moving)
            try:
                sample = self.core.step(command)
            except InvalidInput as error:  # refused: changes nothing, wait for a valid one
                log.warning("motor command %d refused: %s: %s", command.seq, error.field, error.rule)
                continue
            moving = True
            self._publish(sample)

    async def _command_for(self, seq: int, timed: bool) -> MotorCommand:
        """The non-idle command of `seq`; after an idle one (or untimed) wait without a timeout."""
        assert self._motors is not None
        deadline = self.bus.loop.time() + self.lockstep_timeout_s
        while True:
            try:
                if timed:
                    command = await self._motors.get(max(0.0, deadline - self.bus.loop.time()))
                else:
                    command = await anext(self._motors)
            except TimeoutError:
                reason = f"no motor command for sample {seq} within {self.lockstep_timeout_s:g} s"
                log.error("lockstep timeout: %s; motors stopped", reason)
                self.core.step(MotorCommand(seq, _STOP))
                self._event("lockstep-timeout", reason)
                raise LockstepTimeout(reason) from None
            if command.seq != seq:
                continue
            if not command.idle:
                return command
            timed = False

    async def _realtime(self) -> None:
        assert self._motors is not None
        loop = self.bus.loop
        self._event("started", "realtime")
        self._publish(self.core.sample())
        command = MotorCommand(0, _FLOAT, idle=True)
        silent = 0
        armed = False
        deadline = loop.time() + self.phase_s
        while True:
            deadline += self.time_base_s
            if loop.time() - deadline > self.time_base_s:  # the loop stalled: skip, do not rush
                log.warning("realtime clock %.0f ms late, resynchronised", 1000 * (loop.time() - deadline))
                deadline = loop.time()
            await asyncio.sleep(max(0.0, deadline - loop.time()))  # pacing on the wall clock
            latest = None
            while (received := self._motors.get_nowait()) is not None:
                latest = received
            if latest is not None:
                command, silent, armed = latest, 0, True
            else:
                silent += 1
                if armed and silent == self.deadman_time_bases:
                    reason = f"no motor command for {self.deadman_time_bases} time base(s): motors braked"
                    log.warning("deadman: %s", reason)
                    command = MotorCommand(command.seq, _STOP, idle=True)
                    self._event("deadman", reason)
            self.estop.seq = self.sample.seq if self.sample is not None else 0
            if self.estop.stopped():  # the e-stop beats every command, and needs no steerer
                command = MotorCommand(command.seq, _STOP, idle=True)
            try:
                sample = self.core.step(command)
            except InvalidInput as error:
                log.warning(
                    "motor command %d refused: %s: %s; motors floated", command.seq, error.field, error.rule
                )
                command = MotorCommand(command.seq, _FLOAT, idle=True)
                sample = self.core.step(command)
            if self.core.fault.delay_ms > 0:
                await asyncio.sleep(self.core.fault.delay_ms / 1000.0)
            self._publish(sample)

    async def shutdown(self, reason: str) -> None:
        """Stop the clock and the motors; say so on `rcx/event`."""
        if self.task is not None:
            self.task.cancel()
            await asyncio.gather(self.task, return_exceptions=True)
        self._event("stopped", reason)
