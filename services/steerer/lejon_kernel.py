"""The `lejon` controller's sample step for N robots, compiled (numba): the steerer's hot loop.

`LejonController.outputs` hands every robot's leg, pose and ticks to `step`, one loop over robots
in plain scalar arithmetic; the rules are the controller's (services/steerer/lejon.py says why
each is there). It is the only implementation: one robot (the services) and a batch (the
harness, the evaluation) run the same compiled code. Why compiled: through numpy the step was a
hundred small array operations, about 110 µs for one robot, half of a lockstep time base's work.

Canonical form: a right curve is a left one mirrored, with the wheels swapped; the wheel index
`w` of a robot is physical, `c` = its canonical index, so the state (speed, carry) is read and
written in physical order and computed in canonical order.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numba

from services.compiled import threaded
from services.steerer.lejon import CURVE, ROTATE


def _step(
    kind: Any,
    size: Any,
    angle: Any,
    mirror_x: Any,
    mirror_y: Any,
    start: Any,
    cap: Any,
    x: Any,
    y: Any,
    theta: Any,
    moved: Any,
    progress: Any,
    stopped: Any,
    fresh: Any,
    mask: Any,
    speed: Any,
    carry: Any,
    model: Any,
    params: Any,
    power_min: int,
    level_out: Any,
    brake_out: Any,
    stop_after_out: Any,
) -> None:
    """One sample for every robot, in place: the state (speed, carry) of the robots in `mask`, and
    per wheel the level (power_min − 1: float), the brake, and the ticks left to the stop.

    params: axle, tpc, time base s, observer gain, coast floor, coast s, accel (ticks/tb²),
    headroom, lateral gain, lateral limit (rad), lookahead cm, heading gain (per time base),
    heading damping, lag (the share of a speed step reached in two time bases).
    """
    axle, tpc, tb, gain, floor, coast_s = params[0], params[1], params[2], params[3], params[4], params[5]
    accel, headroom, lateral_gain, limit = params[6], params[7], params[8], params[9]
    lookahead, heading_gain, damping, lag = params[10], params[11], params[12], params[13]
    levels = model.shape[0]
    lowest = max(model[0], 1e-9)
    for i in numba.prange(kind.shape[0]):  # robots are independent: threads may split them
        if not mask[i]:  # not stepped: the engine brakes it whatever comes out here
            for w in range(2):
                level_out[i, w], brake_out[i, w], stop_after_out[i, w] = power_min - 1, False, 0
            continue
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
        rem = [0.0, 0.0]  # each canonical wheel's ticks to the commanded end pose
        if is_rotate:
            spin = (size[i] - ct) * axle / 2.0 * tpc
            balance = (progress[i, phys[1]] - progress[i, phys[0]]) / 2.0
            rem[0], rem[1] = spin + balance, spin - balance
        else:
            turn = (goal - ct) * axle / 2.0
            rem[0], rem[1] = (remaining - turn) * tpc, (remaining + turn) * tpc

        # the observer, the coasting, the stop
        obs = [0.0, 0.0]
        ahead = [0.0, 0.0]
        for c in range(2):
            w = phys[c]
            seen = float(moved[i, w])
            obs[c] = seen if fresh[i] else speed[i, w] + gain * (seen - speed[i, w])
            coast = max(obs[c] / tb - floor, 0.0) * coast_s
            stop_after_out[i, w] = math.floor(rem[c] - coast + 0.5)
            ahead[c] = max(rem[c] - coast, 0.0)

        # speed references: the lead on its ramp from rest, the other in proportion
        top = model[cap[i] - power_min]
        lead = max(ahead[0], ahead[1])
        rising = max(obs[0], obs[1]) + accel
        pace = min(top if is_rotate else top * headroom, rising)
        refs = [pace * ahead[0] / max(lead, 1e-9), pace * ahead[1] / max(lead, 1e-9)]
        # the heading loop with cross-track feedback and damping, faded out near the target
        aim = swept - min(max(math.atan(lateral_gain * lateral), -limit), limit)
        fade = 0.0 if is_rotate else min(max(remaining / lookahead - 1.0, 0.0), 1.0)
        steer = (aim - ct) * axle * tpc * heading_gain
        drift = (obs[1] - obs[0]) - (refs[1] - refs[0])
        steer = (steer - damping * drift) * fade
        refs[0], refs[1] = refs[0] - steer / 2.0, refs[1] + steer / 2.0
        if stopped[i, 0] or stopped[i, 1]:  # a wheel whose partner stands drives to its target alone
            refs[0] = top if ahead[0] > 0 else 0.0
            refs[1] = top if ahead[1] > 0 else 0.0

        # power levels: the lag inverted, the PPT1 curve inverted, the fraction carried on
        for c in range(2):
            w = phys[c]
            demand = obs[c] + (refs[c] - obs[c]) / lag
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
            chosen = min(max(math.floor(level + kept + 0.5), power_min - 1.0), float(cap[i]))
            if mask[i]:
                speed[i, w] = obs[c]
                carry[i, w] = min(max(level + kept - chosen, -1.0), 1.0)
            level_out[i, w] = int(chosen)
            brake_out[i, w] = demand < -model[0]


step: Callable[..., None] = numba.njit(cache=True, nogil=True)(_step)
step_parallel: Callable[..., None] = threaded(_step)
"""The same step with the robots split over numba's threads (`lejon.PARALLEL_ROBOTS`)."""
