"""The steerer service: the steerer core on the bus, driven by the RCX's samples (no timer of its own).

It answers every SensorSample with `core.on_sample(sample).command` (same seq) on `rcx/motors`,
then publishes the odometry and, once per figure, SteeringFinished. It keeps the last sample and
its answer: after a `move` (setup + move, or resume) whose held sample was answered idle, it
answers that sample again, so that in lockstep the figure starts on the very sample the in-process
harness starts it on; samples waiting behind the held one when the move comes (a host that
stalled) are passed over for the newest of them, so that a figure never steps on samples from
before it began. A repeated sample (the RCX republishes when a steerer appears) gets the same
answer again without touching the core; an older one is ignored, unless it announces a new boot
epoch (a restarted RCX counts from 0 again): then its counts are the new baseline at once. A
newer one that runs further ahead than the clock allows is refused loudly (`sample_gate.py`).

It watches the drive-model's liveliness token: a steerer drives a figure only under the
drive-model that set it up, so when the token goes mid-figure (a crashed drive-model's goes
within milliseconds) it drops the figure and brakes at once, without waiting for a sample. A
restarted drive-model cancels whatever odometry shows running that it did not start
(`DriveModelCore.on_odometry`).
"""

from __future__ import annotations

import logging

from lejon_bus.bridge import Bus, PresenceChange, Subscription
from lejon_bus.keys import Keys
from lejon_bus.odometry import OdometryMethod
from schemas.profile import ControllerName, DriveParameters
from schemas.rcx import MotorCommand, MotorOutput, SensorSample
from schemas.steer import SteerCancel, SteerCommand, SteerMove, SteerPause, SteerSetup
from services.estop.guard import EStopGuard
from services.steerer.core import SteererCore, SteererStateError, SteerStep
from services.steerer.sample_gate import SampleGate, Verdict

log = logging.getLogger("lejon.steerer")

NAME = "steerer"
SUPERVISOR = "drive-model"
"""The service whose liveliness a running figure needs (`_on_supervisor`)."""
_STOP = MotorOutput("stop")


class SteererService:
    def __init__(
        self,
        bus: Bus,
        keys: Keys,
        profile: DriveParameters,
        controller: ControllerName | None = None,
        odometry: OdometryMethod = OdometryMethod.ARC,
    ) -> None:
        self.bus = bus
        self.keys = keys
        self.core = SteererCore(profile, controller, odometry)
        self.held: SensorSample | None = None
        self._samples: Subscription[SensorSample] | None = None
        self.answer: MotorCommand | None = None
        """The last command published, the answer to `held`."""
        self.gate = SampleGate(profile.time_base_ms / 1000.0)
        """Refuses a sample that runs further ahead than the clock allows (`sample_gate.py`)."""
        self.estop = EStopGuard(bus, keys, NAME, on_stop=self._brake, on_resume=self._reanswer)
        """While stopped every sample is answered with a brake, and the core is not stepped."""

    def start(self) -> None:
        """Declare everything (subscriptions first, then the token), and start the loops."""
        commands = self.bus.subscribe(self.keys.steer_command, SteerCommand)
        samples = self._samples = self.bus.subscribe(self.keys.sensors, SensorSample)
        self.bus.handle(commands, self._on_command, "steerer commands")
        self.bus.handle(samples, self._on_sample, "steerer samples")
        supervisor = self.bus.watch_alive(self.keys.alive(SUPERVISOR))
        self.bus.handle(supervisor, self._on_supervisor, "steerer supervisor")
        self.estop.start()
        self.bus.declare_token(self.keys.alive(NAME))
        log.info("steerer up for robot %s", self.keys.robot)

    def _on_sample(self, sample: SensorSample) -> None:
        self.estop.seq = sample.seq
        if self.estop.stopped():
            self.held = sample
            self._brake()
            return
        self._on_running_sample(sample)

    def _reanswer(self) -> None:
        """After a move (or the e-stop's resume) whose held sample was answered idle, answer it again:
        in lockstep the RCX waits on it."""
        if self.estop.core.stopped:
            return
        if self.held is not None and self.answer is not None and self.answer.idle:
            self._answer(self.core.on_sample(self.held))

    def _on_running_sample(self, sample: SensorSample) -> None:
        if self.held is not None and sample.epoch != self.held.epoch:
            log.info(
                "the RCX restarted (boot epoch %d, was %d): its counts from sample %d are the new baseline",
                sample.epoch,
                self.held.epoch,
                sample.seq,
            )
            self.core.rebase(sample)
            self.held = self.answer = None
        now = self.bus.loop.time()
        joined = self.held is None
        if self.held is not None and self.answer is not None:
            verdict = self.gate.verdict(self.held.seq, sample.seq, now)
            if verdict is Verdict.STALE:
                log.debug("stale sample %d (holding %d) ignored", sample.seq, self.held.seq)
                return
            if verdict is Verdict.REPEAT:
                self.bus.publish(self.keys.motors, self.answer)
                return
            if verdict is Verdict.JUMP:
                log.warning(
                    "sample %d refused: %d ahead of sample %d, the clock allows %d (forged, or another RCX "
                    "with the same boot epoch); %d refused so far",
                    sample.seq,
                    sample.seq - self.held.seq,
                    self.held.seq,
                    self.gate.allowed(self.held.seq, now),
                    self.gate.refused,
                )
                return
            if verdict is Verdict.REJOIN:
                log.warning(
                    "the samples run behind the held sample %d (now %d): it was not from this RCX; "
                    "following the stream, its counts the new baseline",
                    self.held.seq,
                    sample.seq,
                )
                self.core.rebase(sample)
                joined = True
        self.held = sample
        self.gate.taken(sample.seq, now, joined=joined)
        self._answer(self.core.on_sample(sample))

    def _catch_up(self) -> None:
        """Take the newest of the samples waiting, passing over the others, before a figure moves.

        A steerer whose host stalled (a debugger, an overloaded machine) finds the samples the RCX
        sent meanwhile waiting, from before the figure was set up, the robot standing: stepped
        under the new figure they would read as wheels that do not move, and it would fail as
        stalled at once. In lockstep none waits (the RCX waits on the held sample's answer)."""
        newest = None
        while self._samples is not None and (sample := self._samples.get_nowait()) is not None:
            newest = sample
        if newest is not None:
            self._on_sample(newest)  # answered idle: the figure is set up, not yet moving

    def _answer(self, step: SteerStep) -> None:
        if self.estop.core.stopped:  # e.g. a resume of the figure came before the stop's resume
            self._brake()
            return
        self.answer = step.command
        self.bus.publish(self.keys.motors, step.command)  # the loop's critical path goes first
        if step.odometry is not None:
            self.bus.publish(self.keys.steer_odometry, step.odometry)
        if step.finished is not None:
            self.bus.publish(self.keys.steer_finished, step.finished)

    def _on_supervisor(self, change: PresenceChange) -> None:
        """The drive-model is gone mid-figure: nobody supervises the figure, so it stops here."""
        if change.alive or self.core.active is None:
            return
        log.warning("the drive-model is gone: figure %s dropped, motors braked", self.core.active)
        self.core.cancel()
        self._brake()

    def _brake(self) -> None:
        """Both motors braked at once, as the answer to the sample held (an idle stop: a lockstep
        RCX does not step on it; a realtime one applies it at its next step)."""
        seq = self.held.seq if self.held is not None else 0
        self.answer = MotorCommand(seq, (_STOP, _STOP), idle=True)
        self.bus.publish(self.keys.motors, self.answer)

    def _on_command(self, command: SteerCommand) -> None:
        try:
            self._apply(command)
        except SteererStateError as error:
            log.warning("steer command %s refused: %s", type(command).__name__, error)

    def _apply(self, command: SteerCommand) -> None:
        if isinstance(command, SteerSetup):
            self.core.setup(command.command_id, command.figure_index, command.params, command.controller)
            return
        figure = (command.command_id, command.figure_index)
        if self.core.active != figure:
            # none active: the figure ended here before the command came (a cancel racing its
            # finished, at a shutdown): expected; another figure active: a real mismatch
            # cancel: the drive-model cancels each figure it sees odometry of and does not run
            # (a late message of an ended figure among them)
            expected = self.core.active is None or isinstance(command, SteerCancel)
            level = logging.INFO if expected else logging.WARNING
            active = self.core.active
            log.log(level, "steer %s for %s ignored: the active figure is %s", command, figure, active)
            return
        if isinstance(command, SteerMove):
            self._catch_up()
            self.core.move()
            self._reanswer()
        elif isinstance(command, SteerPause):
            self.core.pause()
        elif isinstance(command, SteerCancel):
            self.core.cancel()

    async def shutdown(self, reason: str) -> None:
        """Drop the figure and stop the motors (an idle stop: in lockstep the RCX does not step)."""
        if self.core.active is not None:
            log.info("steerer stopping figure %s: %s", self.core.active, reason)
            self.core.cancel()
        self._brake()
