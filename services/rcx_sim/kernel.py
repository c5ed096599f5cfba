"""The internal steps of one time base for N robots, compiled (numba): the physics' hot loop.

`RcxSimBatch.step` computes per time base what the motor outputs do (numpy, on (N, 2) arrays)
and hands the internal steps to `substeps`, one loop over robots and steps in plain scalar
arithmetic. It is the only implementation: one robot (the services) and a batch (calibration,
evaluation) run the same compiled code. Why compiled: through numpy each internal step was a
dozen ufunc calls, which for N = 1 cost about 1 µs each whatever the size (the single robot spent
85 % of its time there), and for a batch made a dozen passes over memory.

The arithmetic is numpy's, operation for operation, in the same order (no fastmath, no fused
multiply-add), so the results are those of the former numpy loop to the bit: the sinc of the arc
step is numpy's `sin(πx)/(πx)` with x = dθ/(2π) and machine epsilon at 0, clip is
min(max(v, lo), hi),, and a motor's speed uses numpy's sign.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from services.kernel_threads import threaded
from services.rcx_sim.normals import standard_normal

EPS = float(np.finfo(np.float64).eps)


def _substeps(
    speed: Any,
    wheel: Any,
    sensor: Any,
    counted: Any,
    shown: Any,
    update_steps: int,
    update_phase: int,
    pose: Any,
    outputs: Any,
    latency_steps: int,
    armed: Any,
    limit: Any,
    start: Any,
    braked: Any,
    cm_per_tick: Any,
    axle: Any,
    rng: Any,
    moving: Any,
    steps: int,
    slip: float,
    play: float,
    max_step: float,
    dt: float,
    lag: float,
    ddd: bool,
) -> None:
    """Advance every robot by `steps` internal steps, in place.

    speed, wheel, sensor, counted, shown, braked, armed, limit, start, cm_per_tick: (N, 2); pose: (3, N)
    x, y, θ; outputs: (3, 4, N, 2) for (previous, current, brake) × (driven, target, decel, keep);
    rng: (N, 4) each robot's PCG64 state (`normals`), two slip draws per internal step (left,
    right) when slip > 0. moving: (N,) the robots to advance; the others are left untouched.
    shown: the counts as the sensor shows them, `counted` as of its last update, every
    `update_steps` internal steps (after the steps i with (update_phase + i + 1) % update_steps
    == 0; 1: every step); the stop after N ticks watches those.
    Robots are independent: `prange` may split them over threads.
    """
    n = speed.shape[0]
    use_noise = slip > 0.0
    half_dt = dt / 2.0
    half_play = play / 2.0
    for r in numba.prange(n):
        if not moving[r]:
            continue
        s0, s1 = speed[r, 0], speed[r, 1]
        w0, w1 = wheel[r, 0], wheel[r, 1]
        e0, e1 = sensor[r, 0], sensor[r, 1]
        c0, c1 = counted[r, 0], counted[r, 1]
        v0, v1 = shown[r, 0], shown[r, 1]
        x, y, theta = pose[0, r], pose[1, r], pose[2, r]
        b0, b1 = braked[r, 0], braked[r, 1]
        for i in range(steps):
            phase = 0 if i < latency_steps else 1
            o0 = 2 if b0 else phase
            o1 = 2 if b1 else phase
            # motor speeds: driven → first-order lag to the target; else friction and back-EMF
            if outputs[o0, 0, r, 0] != 0.0:
                n0 = s0 + (outputs[o0, 1, r, 0] - s0) * lag
            else:
                n0 = np.sign(s0) * max(abs(s0) * outputs[o0, 3, r, 0] - outputs[o0, 2, r, 0], 0.0)
            if outputs[o1, 0, r, 1] != 0.0:
                n1 = s1 + (outputs[o1, 1, r, 1] - s1) * lag
            else:
                n1 = np.sign(s1) * max(abs(s1) * outputs[o1, 3, r, 1] - outputs[o1, 2, r, 1], 0.0)
            if ddd:  # wheels (left, right) = (a − b, a + b) of the motors (primary a, secondary b)
                dw0 = ((s0 - s1) + (n0 - n1)) * half_dt
                dw1 = ((s0 + s1) + (n0 + n1)) * half_dt
            else:
                dw0 = (s0 + n0) * half_dt
                dw1 = (s1 + n1) * half_dt
            s0, s1 = n0, n1
            w0 = w0 + dw0
            w1 = w1 + dw1
            g0 = dw0 * cm_per_tick[r, 0]
            g1 = dw1 * cm_per_tick[r, 1]
            if use_noise:
                g0 = g0 + slip * math.sqrt(abs(g0)) * standard_normal(rng, r)
                g1 = g1 + slip * math.sqrt(abs(g1)) * standard_normal(rng, r)
            ds = (g0 + g1) / 2.0
            dtheta = (g1 - g0) / axle[r]
            half = dtheta / 2.0  # the arc step (lejon_bus.kinematics.arc_step)
            z = np.pi * (half / np.pi)
            if z == 0.0:
                z = EPS
            chord = ds * (math.sin(z) / z)
            mid = theta + half
            x = x + chord * math.cos(mid)
            y = y + chord * math.sin(mid)
            theta = theta + dtheta
            # sensors: gear play around the wheel, then at most max_step ticks per internal step
            f0 = min(max(e0, w0 - half_play), w0 + half_play)
            f1 = min(max(e1, w1 - half_play), w1 + half_play)
            c0 = c0 + min(max(f0 - e0, -max_step), max_step)
            c1 = c1 + min(max(f1 - e1, -max_step), max_step)
            e0, e1 = f0, f1
            if (update_phase + i + 1) % update_steps == 0:
                v0, v1 = c0, c1
            k0 = abs(math.floor(v0) - start[r, 0])
            k1 = abs(math.floor(v1) - start[r, 1])
            if ddd:
                k0 = k1 = k0 + k1
            b0 = b0 or (armed[r, 0] and k0 >= limit[r, 0])
            b1 = b1 or (armed[r, 1] and k1 >= limit[r, 1])
        speed[r, 0], speed[r, 1] = s0, s1
        wheel[r, 0], wheel[r, 1] = w0, w1
        sensor[r, 0], sensor[r, 1] = e0, e1
        counted[r, 0], counted[r, 1] = c0, c1
        shown[r, 0], shown[r, 1] = v0, v1
        pose[0, r], pose[1, r], pose[2, r] = x, y, theta
        braked[r, 0], braked[r, 1] = b0, b1


def _drive(
    mode: Any,
    power: Any,
    codes: Any,
    gain: Any,
    speed_table: Any,
    reversed_sign: float,
    ddd: bool,
    turn_speed_factor: float,
    brake_decel: float,
    float_decel: float,
    brake_keep: float,
    dt: float,
    out: Any,
) -> None:
    """What the motor outputs (mode, power), (N, 2), do on each internal step → out (4, N, 2).

    codes: the mode numbers (forward, backward, stop). out: (driven, target, decel, keep), see
    `physics.DRIVEN`. The speed table is indexed by the power level, clipped to its range.
    """
    forward, backward, stop = codes[0], codes[1], codes[2]
    top = speed_table.shape[0] - 1
    for r in range(mode.shape[0]):
        t0, t1 = 0.0, 0.0  # scalars: an array here would be a heap allocation per robot
        for m in range(2):
            driven = mode[r, m] == forward or mode[r, m] == backward
            out[0, r, m] = 1.0 if driven else 0.0
            if driven:
                direction = (1.0 if mode[r, m] == forward else -1.0) * reversed_sign
                target = direction * gain[r, m] * speed_table[min(max(power[r, m], 0), top)]
                if m == 0:
                    t0 = target
                else:
                    t1 = target
            braking = mode[r, m] == stop
            out[2, r, m] = (brake_decel if braking else float_decel) * dt
            out[3, r, m] = brake_keep if braking else 1.0
        w0, w1 = (t0 - t1, t0 + t1) if ddd else (t0, t1)
        spread = abs(w0) + abs(w1)
        share = abs(w1 - w0) / (spread if spread > 0 else 1.0)
        scale = 1.0 - (1.0 - turn_speed_factor) * share
        out[1, r, 0] = t0 * scale
        out[1, r, 1] = t1 * scale


substeps: Callable[..., None] = numba.njit(cache=True, nogil=True)(_substeps)
substeps_parallel: Callable[..., None] = threaded(_substeps)
"""The same steps with the robots split over numba's threads (`compiled.PARALLEL_ROBOTS`)."""
drive: Callable[..., None] = numba.njit(cache=True, nogil=True)(_drive)
