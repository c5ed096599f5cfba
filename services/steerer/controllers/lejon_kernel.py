"""The steerer's sample for N robots under the `lejon` controller, compiled (numba): its hot loop.

`SteererEngine.step` hands the engine's arrays (raw counts, the pose, the figure's state) and the
controller's to `step` (through `LejonController.step`), one loop over robots in plain scalar
arithmetic: the counts, the odometry (report 1.3.2), the controller's rules
(services/steerer/controllers/lejon.py says why each is there) and the engine's (a stopped wheel stays
braked, when a figure is finished). It is the only implementation of that sample: one robot (the
services) and a batch (the harness, the evaluation) run the same compiled code. Why compiled:
through numpy the controller was a hundred small array operations, about 110 µs for one robot,
and the engine's part around it some 60 more per sample (about 200 ns per robot of a batch of
10,000, now about 20 in the loop). The arithmetic is numpy's, operation for operation (no
fastmath), hence the same results to the bit as the numpy engine had.

Canonical form: a right curve is a left one mirrored, with the wheels swapped; the wheel index
`w` of a robot is physical, `c` = its canonical index, so the state (speed, carry) is read and
written in physical order and computed in canonical order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba
import numpy as np

from services.codes import BACKWARD, CURVE, FLOAT, FORWARD, ROTATE, STOP
from services.kernel_threads import threaded

EPS = float(np.finfo(np.float64).eps)


@numba.njit(cache=True, nogil=True)
def _observe(
    seen: int, speed: float, fresh: bool, rem: float, gain: float, tb: float, floor: float, coast_s: float
) -> tuple[float, float, int]:
    """One wheel: its observed speed (ticks per time base), the ticks ahead once the coasting
    its speed predicts is taken off, and the ticks after which the brick is to brake it."""
    obs = float(seen) if fresh else speed + gain * (float(seen) - speed)
    coast = max(obs / tb - floor, 0.0) * coast_s
    return obs, max(rem - coast, 0.0), math.floor(rem - coast + 0.5)


def _step(
    raw: Any,
    stepped: Any,
    sign: int,
    odometry: Any,
    seed_odometry: bool,
    done: Any,
    started: Any,
    last: Any,
    travel: Any,
    x: Any,
    y: Any,
    theta: Any,
    time_base: Any,
    stopped: Any,
    fresh: Any,
    error: Any,
    kind: Any,
    size: Any,
    angle: Any,
    mirror_x: Any,
    mirror_y: Any,
    start: Any,
    direction: Any,
    power: Any,
    speed: Any,
    carry: Any,
    model: Any,
    params: Any,
    power_min: int,
    power_max: int,
    motors_reversed: bool,
    sample_stop: bool,
    mode_out: Any,
    power_out: Any,
    stop_after_out: Any,
    finished_out: Any,
) -> None:
    """One sample for every robot: the engine's state (done … error) and the controller's (speed,
    carry) in place for the robots `stepped` and not done, and per robot and wheel the motor
    mode, power and the ticks left to the stop (−1: none, the `sample` stop rule).

    The engine's part (`SteererEngine.step`): the counts since the last sample, the odometry
    (report 1.3.2, `lejon_bus.odometry`: the arc step, or the 2006 report's form), a stopped wheel stays
    braked, the figure ends on the first sample after both wheels are braked that shows no tick
    change. odometry: left scale, right scale, TPC, axle cm.

    params: axle, tpc, time base s, observer gain, coast floor, coast s, accel (ticks/tb²),
    headroom, lateral gain, lateral limit (rad), lookahead cm, heading gain (per time base),
    heading damping, lag (the share of a speed step reached in two time bases).
    """
    axle, tpc, tb, gain, floor, coast_s = params[0], params[1], params[2], params[3], params[4], params[5]
    accel, headroom, lateral_gain, limit = params[6], params[7], params[8], params[9]
    lookahead, heading_gain, damping, lag = params[10], params[11], params[12], params[13]
    left_scale, right_scale, odo_tpc, odo_axle = odometry[0], odometry[1], odometry[2], odometry[3]
    levels = model.shape[0]
    lowest = max(model[0], 1e-9)
    for i in numba.prange(kind.shape[0]):  # robots are independent: threads may split them
        finished_out[i] = False
        if not stepped[i] or done[i]:  # not stepped: braked, nothing else changes
            for w in range(2):
                mode_out[i, w], power_out[i, w] = STOP, 0
                stop_after_out[i, w] = -1 if sample_stop else 0
            continue
        # the ticks since the last sample (none on a figure's first), the odometry (1.3.2)
        if not started[i]:
            last[i, 0], last[i, 1] = raw[i, 0], raw[i, 1]
        d0, d1 = sign * (raw[i, 0] - last[i, 0]), sign * (raw[i, 1] - last[i, 1])
        last[i, 0], last[i, 1] = raw[i, 0], raw[i, 1]
        travel[i, 0] += d0
        travel[i, 1] += d1
        left, right = float(d0) * left_scale, float(d1) * right_scale
        ds = (right + left) / (2.0 * odo_tpc)
        dtheta = (right - left) / (odo_axle * odo_tpc)
        if seed_odometry:  # x(n) = sum ds cos θ(n), with the heading after the step
            theta[i] = theta[i] + dtheta
            x[i] = x[i] + ds * math.cos(theta[i])
            y[i] = y[i] + ds * math.sin(theta[i])
        else:  # the arc (lejon_bus.kinematics.arc_step), numpy's sinc: sin(πx)/(πx), eps at 0
            half = dtheta / 2.0
            z = np.pi * (half / np.pi)
            if z == 0.0:
                z = EPS
            chord = ds * (math.sin(z) / z)
            mid = theta[i] + half
            x[i] = x[i] + chord * math.cos(mid)
            y[i] = y[i] + chord * math.sin(mid)
            theta[i] = theta[i] + dtheta
        if started[i]:
            time_base[i] += 1
        started[i] = True
        moved = (direction[i, 0] * d0, direction[i, 1] * d1)
        progress = (direction[i, 0] * travel[i, 0], direction[i, 1] * travel[i, 1])
        cap = min(max(max(power[i, 0], power[i, 1]), power_min), power_max)

        # the pose in the leg's commanded frame, mirrored into canonical form
        x0, y0, t0 = start[i, 0], start[i, 1], start[i, 2]
        gx = x0 + math.cos(t0) * x[i] - math.sin(t0) * y[i]
        gy = y0 + math.sin(t0) * x[i] + math.cos(t0) * y[i]
        gt = t0 + theta[i]
        mx, my = mirror_x[i], mirror_y[i]
        cx, cy, ct = mx * gx, my * gy, mx * my * gt
        is_curve, is_rotate = kind[i] == CURVE, kind[i] == ROTATE
        swap = is_curve and my < 0.0
        phys = (1, 0) if swap else (0, 1)  # phys[c]: the physical wheel of canonical wheel c

        # progress: the remaining path, the heading at its end, the ideal heading here
        swept, lateral = 0.0, cy
        if is_curve:
            radius = size[i]
            polar = math.atan2(cx, radius - cy)
            swept = ct + (polar - ct + math.pi) % (2.0 * math.pi) - math.pi
            remaining = radius * (angle[i] - swept)
            goal = angle[i]
            lateral = radius - math.hypot(cx, radius - cy)
        else:
            remaining = size[i] - cx
            goal = 0.0
        # each canonical wheel's ticks to the commanded end pose (scalars: a list is a heap
        # allocation per robot and sample)
        if is_rotate:
            spin = (size[i] - ct) * axle / 2.0 * tpc
            balance = (progress[phys[1]] - progress[phys[0]]) / 2.0
            rem0, rem1 = spin + balance, spin - balance
        else:
            turn = (goal - ct) * axle / 2.0
            rem0, rem1 = (remaining - turn) * tpc, (remaining + turn) * tpc

        # the observer, the coasting, the stop
        obs0, ahead0, stop0 = _observe(
            moved[phys[0]], speed[i, phys[0]], fresh[i], rem0, gain, tb, floor, coast_s
        )
        obs1, ahead1, stop1 = _observe(
            moved[phys[1]], speed[i, phys[1]], fresh[i], rem1, gain, tb, floor, coast_s
        )

        # speed references: the lead on its ramp from rest, the other in proportion
        top = model[cap - power_min]
        lead = max(ahead0, ahead1)
        rising = max(obs0, obs1) + accel
        pace = min(top if is_rotate else top * headroom, rising)
        ref0, ref1 = pace * ahead0 / max(lead, 1e-9), pace * ahead1 / max(lead, 1e-9)
        # the heading loop with cross-track feedback and damping, faded out near the target
        aim = swept - min(max(math.atan(lateral_gain * lateral), -limit), limit)
        fade = 0.0 if is_rotate else min(max(remaining / lookahead - 1.0, 0.0), 1.0)
        steer = (aim - ct) * axle * tpc * heading_gain
        drift = (obs1 - obs0) - (ref1 - ref0)
        steer = (steer - damping * drift) * fade
        ref0, ref1 = ref0 - steer / 2.0, ref1 + steer / 2.0
        was_stopped = stopped[i, 0], stopped[i, 1]
        if was_stopped[0] or was_stopped[1]:  # a wheel whose partner stands drives to its target alone
            ref0 = top if ahead0 > 0 else 0.0
            ref1 = top if ahead1 > 0 else 0.0

        # power levels: the lag inverted, the PPT1 curve inverted, the fraction carried on;
        # a wheel with no tick left is braked from now on (the engine's rule for every controller)
        for c in range(2):
            w = phys[c]
            obs, ref, left_to_stop = (obs1, ref1, stop1) if c else (obs0, ref0, stop0)
            demand = obs + (ref - obs) / lag
            if demand < model[0]:
                level = power_min - 1.0 + min(max(demand / lowest, 0.0), 1.0)
            elif demand >= model[levels - 1]:
                level = float(power_min + levels - 1)
            else:
                j = 0
                while model[j + 1] <= demand:
                    j += 1
                level = power_min + j + (demand - model[j]) / (model[j + 1] - model[j])
            kept = 0.0 if fresh[i] else carry[i, w]
            chosen = min(max(math.floor(level + kept + 0.5), power_min - 1.0), float(cap))
            speed[i, w] = obs
            carry[i, w] = min(max(level + kept - chosen, -1.0), 1.0)
            stopped[i, w] = was_stopped[w] or left_to_stop <= 0
            forward = FORWARD if (direction[i, w] > 0) != motors_reversed else BACKWARD
            if stopped[i, w] or demand < -model[0]:
                mode_out[i, w], power_out[i, w] = STOP, 0
            elif chosen < power_min:
                mode_out[i, w], power_out[i, w] = FLOAT, 0
            else:
                mode_out[i, w], power_out[i, w] = forward, int(chosen)
            stop_after_out[i, w] = -1 if sample_stop else (0 if stopped[i, w] else left_to_stop)
        error[i] = 0.0
        finished_out[i] = was_stopped[0] and was_stopped[1] and d0 == 0 and d1 == 0
        done[i] = done[i] or finished_out[i]
        fresh[i] = False


step: Callable[..., None] = numba.njit(cache=True, nogil=True)(_step)
step_parallel: Callable[..., None] = threaded(_step)
"""The same step with the robots split over numba's threads (`compiled.PARALLEL_ROBOTS`)."""
