"""The simulated RCX robot for a batch of N robots: motors, wheels, gear play, sensors, ground truth.

Pure and deterministic: each robot draws from its own generator, seeded by
`np.random.SeedSequence(seed)`, in the same order whatever the batch (the slip inside the
compiled internal steps, `normals`), so robot i of a batch is the same robot as a single run
with its seed. Wheel positions and speeds are in ticks (TICKS#
per wheel turn, eq. 1.2.5), ground travel in cm; every parameter is in the profile's `[sim]`.

Motors (report 1.3.3): a power level sets torque, not speed. A driven wheel approaches the PPT1
speed of its level under load (eq. 1.3.4, scaled by battery and the motor's gain) with a
first-order lag; floating it decelerates at a constant rate (friction), braked (stop) at a
constant rate plus the short-circuited motor's back-EMF, which is proportional to the speed:
the coasting after a stop grows with v² from friction and with v from the back-EMF. The outputs
computed for a sample take effect `command_latency_ms` later (the brick's own computing time).
DDD: the primary motor turns both wheels the same way, the secondary opposite ways (v_l = a − b,
v_r = a + b, chapter 2.2).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from lejon_bus.kinematics import Constants, FloatArray
from schemas.profile import DriveParameters
from services import kernel_threads
from services.codes import BACKWARD, FLOAT, FORWARD, STOP, IntArray
from services.kernel_threads import chunked

_CODES = np.array([FORWARD, BACKWARD, STOP], dtype=np.int64)


def ppt1_speed(profile: DriveParameters, power: float) -> float:
    """v(p) of eq. 1.3.4 in ticks per second."""
    m = profile.ppt1
    per_period = m.ks * (1.0 - (1.0 - m.tv / m.t1) * math.exp(-power / m.t1))
    return per_period * 1000.0 / m.ks_time_base_ms


DRIVEN, TARGET, DECEL, KEEP = range(4)
"""Motor outputs as the physics sees them, one float array (4, N, 2) per robot and motor:
DRIVEN 1 or 0; TARGET the speed a driven wheel approaches (PPT1 under load), ticks/s; DECEL the
constant deceleration of an undriven wheel per internal step, ticks/s; KEEP the factor on an
undriven wheel's speed per internal step (the brake's back-EMF), 1 floating."""
PREVIOUS, CURRENT, BRAKE = range(3)
"""The three outputs a time base's internal steps choose from (`RcxSimBatch._outputs`)."""


class RcxSimBatch:
    """N robots advancing in lockstep, one time base per `step`."""

    def __init__(
        self, profile: DriveParameters, seeds: Sequence[int], noise: bool = True, stream: int = 0
    ) -> None:
        """`stream` > 0: the same robots (their draws of motors, wheels, axle, play) on other
        slip noise, as the same robot drives new runs on another day (each stream its own
        independent generator, spawned from the seed); 0 continues the seed's own generator."""
        from services.rcx_sim import kernel, normals  # numba takes 0.4 s to import: a simulation pays it

        self._kernel = kernel
        self.profile = profile
        self.noise = noise
        n = self.n = len(seeds)
        sim = profile.sim
        k = Constants.of(profile)
        self.substeps = max(1, round(profile.time_base_ms / sim.internal_step_ms))
        self.dt = profile.time_base_ms / 1000.0 / self.substeps
        self._lag = 1.0 - math.exp(-self.dt / (sim.motor_lag_ms / 1000.0))
        tau = sim.brake_time_constant_ms / 1000.0
        self._brake_keep = math.exp(-self.dt / tau) if tau > 0 else 1.0
        """Speed kept per internal step by the braked motor's back-EMF (∝ speed)."""
        levels = range(profile.power_max + 1)
        self._speed = np.array([ppt1_speed(profile, p) for p in levels])
        state = normals.seeded(seeds)
        """Each robot's generator `default_rng(SeedSequence(seed))` as its PCG64 state (`normals`)."""

        gain = np.full((n, 2), sim.battery)
        mismatch = np.zeros(n)
        axle = np.full(n, profile.axle_cm)
        offset = np.zeros((n, 2))
        phase = np.full((n, 2), 0.5)
        if noise:
            draws, uniform = np.empty((n, 4)), np.empty((n, 4))
            normals.fill(state, draws)  # robot by robot: standard_normal(4), then uniform(size=4)
            normals.fill_uniform(state, uniform)
            bias = np.array([1.0 - sim.motor_gain_mismatch / 2.0, 1.0 + sim.motor_gain_mismatch / 2.0])
            gain = gain * bias * (1.0 + sim.motor_gain_sd * draws[:, 0:2])
            mismatch = sim.wheel_diameter_sd * draws[:, 2]
            axle = axle * sim.axle_scale * (1.0 + sim.axle_sd * draws[:, 3])
            offset = (uniform[:, 0:2] - 0.5) * sim.backlash_ticks
            phase = uniform[:, 2:4]
        if stream:
            spawned = (np.random.SeedSequence(seed, spawn_key=(stream,)) for seed in seeds)
            state = normals.states([np.random.default_rng(sequence) for sequence in spawned])
        diameter = profile.wheel_diameter_cm * (sim.rolling_diameter_scale if noise else 1.0)
        diameters = np.stack([diameter * (1.0 - mismatch / 2.0), diameter * (1.0 + mismatch / 2.0)], axis=1)
        self.gain = gain
        self.nominal_gain = gain.copy()
        """The motors' gains at full battery; a sagging battery (`sag`) scales `gain` from these."""
        self.stalled = np.zeros((n, 2), dtype=np.bool_)
        """Motors that are jammed (a fault): their wheels stand still whatever the outputs."""
        self.axle = axle
        self.cm_per_tick = np.pi * diameters / k.ticks_effective
        self.play = sim.backlash_ticks if noise else 0.0
        self.slip = sim.slip_sd if noise else 0.0
        self.max_step = sim.sensor_max_rate * self.dt if noise else math.inf

        self.speed = np.zeros((n, 2))
        """Motor speeds: DD the wheels (left, right), DDD (primary, secondary), ticks/s."""
        self.wheel = phase.copy()
        self.sensor = phase + offset
        self.counted = self.sensor.copy()
        self.shown = self.counted.copy()
        """The counts as the sensor shows them: `counted` as of its last update (`sensor_update_ms`)."""
        self.origin = np.floor(self.counted)
        self.x, self.y, self.theta = np.zeros(n), np.zeros(n), np.zeros(n)
        self.seq = 0
        self.latency_steps = min(self.substeps, round(sim.command_latency_ms / 1000.0 / self.dt))
        """Internal steps of a time base that still run on the previous outputs."""
        self.update_steps = max(1, round(sim.sensor_update_ms / 1000.0 / self.dt))
        """Internal steps from one update of the sensors' counts to the next."""
        idle = np.full((n, 2), FLOAT, dtype=np.int64)
        stop = np.full((n, 2), STOP, dtype=np.int64)
        zero = np.zeros((n, 2), dtype=np.int64)
        self._outputs = np.stack([self._drive(idle, zero), self._drive(idle, zero), self._drive(stop, zero)])
        """PREVIOUS and CURRENT time base's outputs, and BRAKE: what a motor that braked by itself
        (at its `stop_after` count) does."""
        self.rng_state = state
        """Each robot's generator after its set-up draws, (N, 4): the internal steps draw the slip
        from it, the same numbers as the generator's `standard_normal()` one after another."""

    def geometry(self) -> tuple[FloatArray, FloatArray]:
        """Each robot's true wheel diameters (N, 2: left, right) and effective axle (N,), in cm:
        its own E_d = d_r/d_l and E_b = axle/axle_cm, to check a calibration against. Read-only."""
        diameters = self.cm_per_tick * Constants.of(self.profile).ticks_effective / np.pi
        return diameters.copy(), self.axle.copy()

    @property
    def time_ms(self) -> float:
        return self.seq * float(self.profile.time_base_ms)

    def raw(self) -> IntArray:
        """Cumulative raw counts (N, 2), counting backward where the profile says so."""
        counts: IntArray = (np.floor(self.shown) - self.origin).astype(np.int64)
        return -counts if self.profile.sensors_count_backward else counts

    def wheel_speeds(self) -> FloatArray:
        if self.profile.drive == "ddd":
            a, b = self.speed[:, 0], self.speed[:, 1]
            return np.stack([a - b, a + b], axis=1)
        return self.speed

    def _drive(self, mode: IntArray, power: IntArray, out: FloatArray | None = None) -> FloatArray:
        """What the motor outputs (mode, power) do to the wheels on one internal step (4, N, 2),
        into `out` when given (a time base's CURRENT slot: no array made per sample)."""
        sim = self.profile.sim
        out = np.empty((4, self.n, 2)) if out is None else out
        # on one thread: threaded (prange, chunks) it took 87-125 µs at 10,000 robots here against
        # 69-93 µs, both cores busy with other work; it is ~2 % of the internal steps' time
        self._kernel.drive(
            np.ascontiguousarray(mode, dtype=np.int64),
            np.ascontiguousarray(power, dtype=np.int64),
            _CODES,
            self.gain,
            self._speed,
            -1.0 if self.profile.motors_reversed else 1.0,
            self.profile.drive == "ddd",
            sim.turn_speed_factor,
            sim.brake_decel,
            sim.float_decel,
            self._brake_keep,
            self.dt,
            out,
        )
        return out

    def sag(self, battery: FloatArray) -> None:
        """The battery of each robot (N,) at this share of its torque (a fault; 1: as calibrated)."""
        self.gain = self.nominal_gain * np.asarray(battery, dtype=np.float64)[:, None]

    def step(
        self,
        mode: IntArray,
        power: IntArray,
        stop_after: IntArray | None = None,
        moving: npt.NDArray[np.bool_] | None = None,
    ) -> IntArray:
        """Apply (mode, power) arrays (N, 2) for one time base; returns the raw counts after it.

        The outputs take effect `command_latency_ms` into the time base; until then the previous
        time base's outputs still drive the motors. `stop_after` (N, 2, −1 for none): the brick
        brakes a motor by itself on the internal step its wheel's sensor shows that many ticks
        since the sample (DDD: both motors, when the two counts add up to the sum) — a sensor
        listener, not the steerer's next sample; the sensor updates every `sensor_update_ms`.
        `moving` (N,): only these robots advance, the others stand as they are, their time and
        their draws too (a batch's robots whose runs have ended: nothing reads them any more);
        None: every robot."""
        self._outputs[PREVIOUS] = self._outputs[CURRENT]
        self._drive(mode, power, self._outputs[CURRENT])
        if self.stalled.any():  # a jammed motor: not driven, stopped within the step, every output
            self._outputs[:, 0][:, self.stalled] = 0.0
            self._outputs[:, 2][:, self.stalled] = math.inf
            self._outputs[:, 3][:, self.stalled] = 0.0
        limit = np.full((self.n, 2), -1, dtype=np.int64) if stop_after is None else stop_after
        armed = limit >= 0
        if self.profile.drive == "ddd":
            armed = np.repeat(armed.all(axis=1, keepdims=True), 2, axis=1)
            limit = np.repeat(limit.sum(axis=1, keepdims=True), 2, axis=1)
        start = np.floor(self.shown)
        braked = armed & (limit <= 0)
        pose = np.stack([self.x, self.y, self.theta])
        threads = self.n >= kernel_threads.PARALLEL_ROBOTS
        with chunked() if threads else contextlib.nullcontext():
            (self._kernel.substeps_parallel if threads else self._kernel.substeps)(
                self.speed,
                self.wheel,
                self.sensor,
                self.counted,
                self.shown,
                self.update_steps,
                self.seq * self.substeps % self.update_steps,
                pose,
                self._outputs,
                self.latency_steps,
                armed,
                limit,
                start,
                braked,
                self.cm_per_tick,
                self.axle,
                self.rng_state,
                np.ones(self.n, dtype=np.bool_)
                if moving is None
                else np.ascontiguousarray(moving, dtype=np.bool_),
                self.substeps,
                self.slip,
                self.play,
                self.max_step,
                self.dt,
                self._lag,
                self.profile.drive == "ddd",
            )
        self.x, self.y, self.theta = pose[0], pose[1], pose[2]
        self.seq += 1
        return self.raw()
