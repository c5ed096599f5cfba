"""The simulated RCX: PPT1 speed under load, coasting, gear play, tick loss, wiring, determinism."""

from __future__ import annotations

import math

import msgspec
import numpy as np
import pytest

from lejon_bus.errors import InvalidInput
from lejon_bus.profile import load_profile
from schemas.common import WheelPair
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, MotorOutput
from services.codes import BACKWARD, FLOAT, FORWARD, STOP
from services.rcx_sim.core import RcxSimCore
from services.rcx_sim.physics import RcxSimBatch, ppt1_speed

DIDI = load_profile("didi")


def with_sim(profile: DriveParameters, **sim: float) -> DriveParameters:
    return msgspec.structs.replace(profile, sim=msgspec.structs.replace(profile.sim, **sim))


def drive(batch: RcxSimBatch, mode: int, power: int, steps: int) -> None:
    for _ in range(steps):
        batch.step(np.full((batch.n, 2), mode), np.full((batch.n, 2), power))


def test_ppt1_speed_by_hand() -> None:
    # eq. 1.3.4: v(0) = K_s T_v/T_1 = 15.3 · 0.2786/1.7371 = 2.4539 ticks per 200 ms
    assert ppt1_speed(DIDI, 0) == pytest.approx(15.3 * 0.2786 / 1.7371 * 5)
    assert ppt1_speed(DIDI, 7) == pytest.approx(
        15.3 * (1 - (1 - 0.2786 / 1.7371) * math.exp(-7 / 1.7371)) * 5
    )


@pytest.mark.parametrize("power", [0, 3, 7])
def test_a_driven_wheel_settles_at_the_ppt1_speed_scaled_by_the_battery(power: int) -> None:
    profile = with_sim(DIDI, battery=0.8, motor_lag_ms=100.0)
    batch = RcxSimBatch(profile, [0], noise=False)
    drive(batch, FORWARD, power, 30)  # 3 s ≫ the motor lag
    assert batch.speed[0].tolist() == pytest.approx([0.8 * ppt1_speed(DIDI, power)] * 2, rel=1e-6)
    before = batch.wheel.copy()
    drive(batch, FORWARD, power, 10)
    assert (batch.wheel - before)[0, 0] == pytest.approx(0.8 * ppt1_speed(DIDI, power), rel=1e-6)


def test_coasting_after_a_stop_is_v_squared_over_2a() -> None:
    profile = with_sim(
        DIDI, brake_decel=500.0, float_decel=100.0, brake_time_constant_ms=0.0, command_latency_ms=0.0
    )
    for mode, decel in ((STOP, 500.0), (FLOAT, 100.0)):
        batch = RcxSimBatch(profile, [0], noise=False)
        drive(batch, FORWARD, 7, 30)
        v = batch.speed[0, 0]
        at_stop = batch.wheel[0, 0]
        drive(batch, mode, 0, 10)
        assert batch.speed[0, 0] == 0.0
        coast = batch.wheel[0, 0] - at_stop
        assert coast == pytest.approx(v * v / (2 * decel), rel=0.02)


def test_gear_play_loses_the_backlash_on_every_reversal() -> None:
    profile = with_sim(DIDI, backlash_ticks=3.0, slip_sd=0.0)
    batch = RcxSimBatch(profile, [5], noise=True)
    drive(batch, FORWARD, 4, 10)
    assert (batch.wheel - batch.sensor)[0].tolist() == pytest.approx([1.5, 1.5])  # sensor lags by b/2
    wheel, sensor = batch.wheel.copy(), batch.sensor.copy()
    drive(batch, BACKWARD, 4, 10)
    lost = (wheel - batch.wheel) - (sensor - batch.sensor)
    assert lost[0].tolist() == pytest.approx([3.0, 3.0])  # the sensor missed the whole play
    ideal = RcxSimBatch(profile, [5], noise=False)
    drive(ideal, FORWARD, 4, 10)
    assert ideal.wheel.tolist() == ideal.sensor.tolist()


def test_ticks_are_lost_above_the_counters_rate() -> None:
    fast = with_sim(DIDI, sensor_max_rate=40.0, slip_sd=0.0, backlash_ticks=0.0)
    batch = RcxSimBatch(fast, [1], noise=True)
    start_counted, start_wheel = batch.counted.copy(), batch.wheel.copy()
    drive(batch, FORWARD, 7, 20)
    counted, travelled = (batch.counted - start_counted)[0], (batch.wheel - start_wheel)[0]
    assert travelled[0] > 100  # ~75 ticks/s for 2 s
    assert counted[0] <= 40.0 * 2.0 + 1e-9  # at most 40 ticks/s were counted
    normal = RcxSimBatch(with_sim(DIDI, slip_sd=0.0, backlash_ticks=0.0), [1], noise=True)
    c0, w0 = normal.counted.copy(), normal.wheel.copy()
    drive(normal, FORWARD, 7, 20)
    assert (normal.counted - c0)[0].tolist() == pytest.approx((normal.wheel - w0)[0].tolist())


def test_sensors_count_backward_and_motors_can_be_reversed() -> None:
    sim = RcxSimCore(DIDI, 0, noise=False)  # DIDI: counting backward
    forward = MotorCommand(0, (MotorOutput("forward", 5), MotorOutput("forward", 5)))
    for _ in range(5):
        s = sim.step(forward)
    assert s.ticks_left < -10 and s.ticks_right < -10
    assert sim.truth().pose.x_cm > 10
    flipped = msgspec.structs.replace(DIDI, motors_reversed=True, sensors_count_backward=False)
    sim = RcxSimCore(flipped, 0, noise=False)
    for _ in range(5):
        s = sim.step(forward)
    assert s.ticks_left < -10 and sim.truth().pose.x_cm < -10


def test_a_bad_power_level_is_refused_and_changes_nothing() -> None:
    sim = RcxSimCore(DIDI, 0)
    with pytest.raises(InvalidInput) as error:
        sim.step(MotorCommand(0, (MotorOutput("forward", 8), MotorOutput("forward", 1))))
    assert error.value.field == "motors[0].power"
    assert sim.seq == 0 and sim.sample().ticks_left == 0


def test_the_same_seed_is_the_same_robot_and_another_seed_is_not() -> None:
    profile = with_sim(DIDI, motor_gain_sd=0.05, slip_sd=0.05, backlash_ticks=2.0)
    runs = []
    for seed in (3, 3, 4):
        batch = RcxSimBatch(profile, [seed])
        drive(batch, FORWARD, 5, 20)
        runs.append((batch.x[0], batch.y[0], batch.theta[0], batch.raw().tolist()))
    assert runs[0] == runs[1]
    assert runs[0] != runs[2]


def test_robot_i_of_a_batch_is_the_single_robot_of_its_seed() -> None:
    profile = with_sim(DIDI, motor_gain_sd=0.05, slip_sd=0.05, backlash_ticks=2.0, wheel_diameter_sd=0.01)
    seeds = [11, 12, 13, 14]
    batch = RcxSimBatch(profile, seeds)
    powers = np.array([[7, 6], [3, 3], [0, 1], [5, 2]])
    for _ in range(15):
        batch.step(np.full((4, 2), FORWARD), powers)
    for i, seed in enumerate(seeds):
        single = RcxSimBatch(profile, [seed])
        for _ in range(15):
            single.step(np.full((1, 2), FORWARD), powers[i : i + 1])
        assert (single.x[0], single.y[0], single.theta[0]) == (batch.x[i], batch.y[i], batch.theta[i])
        assert single.raw()[0].tolist() == batch.raw()[i].tolist()


def test_ddd_wheels_are_the_sum_and_difference_of_the_two_motors() -> None:
    hilde = load_profile("hilde")
    batch = RcxSimBatch(hilde, [0], noise=False)
    batch.step(np.array([[FORWARD, STOP]]), np.array([[5, 0]]))
    speeds = batch.wheel_speeds()[0]
    assert speeds[0] == speeds[1] > 0  # primary only: both wheels the same way
    batch = RcxSimBatch(hilde, [0], noise=False)
    batch.step(np.array([[STOP, FORWARD]]), np.array([[0, 5]]))
    speeds = batch.wheel_speeds()[0]
    assert speeds[1] == -speeds[0] > 0  # secondary only: opposite ways, a left turn


def test_the_outputs_of_a_sample_take_effect_after_the_command_latency() -> None:
    # A wheel at its steady speed v, braked: it runs on at v for the latency, then coasts v²/2a.
    coasts = {}
    for latency in (0.0, 40.0):
        profile = with_sim(
            DIDI,
            command_latency_ms=latency,
            brake_decel=500.0,
            brake_time_constant_ms=0.0,
            motor_lag_ms=100.0,
        )
        batch = RcxSimBatch(profile, [0], noise=False)
        drive(batch, FORWARD, 7, 30)
        v, at_stop = batch.speed[0, 0], batch.wheel[0, 0]
        drive(batch, STOP, 0, 10)
        coasts[latency] = batch.wheel[0, 0] - at_stop
    assert coasts[0.0] == pytest.approx(v * v / (2 * 500.0), rel=0.02)
    assert coasts[40.0] - coasts[0.0] == pytest.approx(v * 0.040, rel=1e-6)
    # from rest: nothing moves before the first command takes effect (8 of 20 internal steps)
    late = RcxSimBatch(with_sim(DIDI, command_latency_ms=40.0), [0], noise=False)
    now = RcxSimBatch(with_sim(DIDI, command_latency_ms=0.0), [0], noise=False)
    drive(late, FORWARD, 7, 1)
    drive(now, FORWARD, 7, 1)
    assert 0.0 < late.wheel[0, 0] - 0.5 < now.wheel[0, 0] - 0.5


@pytest.mark.parametrize("power", [2, 7])
def test_the_back_emf_brake_makes_the_coasting_grow_with_the_speed_not_its_square(power: int) -> None:
    # dv/dt = −v/τ (a_brake ≈ 0): the wheel coasts ∫ v e^{−t/τ} dt = v·τ after the stop.
    profile = with_sim(
        DIDI, brake_decel=1e-6, brake_time_constant_ms=50.0, motor_lag_ms=100.0, command_latency_ms=0.0
    )
    batch = RcxSimBatch(profile, [0], noise=False)
    drive(batch, FORWARD, power, 30)
    v, at_stop = batch.speed[0, 0], batch.wheel[0, 0]
    drive(batch, STOP, 0, 20)
    assert batch.speed[0, 0] < 1e-3 * v
    assert batch.wheel[0, 0] - at_stop == pytest.approx(v * 0.050, rel=0.01)
    # floating is not braked by the back-EMF: the same wheel coasts v²/2a on friction alone
    floating = RcxSimBatch(profile, [0], noise=False)
    drive(floating, FORWARD, power, 30)
    start = floating.wheel[0, 0]
    drive(floating, FLOAT, 0, 20)
    assert floating.wheel[0, 0] - start == pytest.approx(v * v / (2 * profile.sim.float_decel), rel=0.02)


def instant_brake(profile: DriveParameters) -> DriveParameters:
    """A brake that stops the wheel within one internal step: what it counts is where it braked."""
    return with_sim(profile, brake_decel=1e6, brake_time_constant_ms=0.0, command_latency_ms=0.0)


def test_stop_after_brakes_each_motor_on_its_tick_within_the_time_base() -> None:
    profile = instant_brake(DIDI)
    free, limited = RcxSimBatch(profile, [0], noise=False), RcxSimBatch(profile, [0], noise=False)
    for batch in (free, limited):
        drive(batch, FORWARD, 7, 20)  # steady at ~7 ticks per time base
    before = limited.raw()[0].copy()
    forward = np.full((1, 2), FORWARD)
    free.step(forward, np.full((1, 2), 7))
    limited.step(forward, np.full((1, 2), 7), np.array([[2, 5]]))
    assert (abs(free.raw()[0] - before) >= 6).all()  # a whole time base at speed
    assert abs(limited.raw()[0] - before).tolist() == [2, 5]  # braked on the 2nd and the 5th tick
    assert (limited.speed[0] == 0.0).all()
    # a limit of 0 brakes at once, even during the command latency (the brick's own reaction):
    # the wheel rolls only its braking distance, not the ~3 ticks of the 40 ms latency
    late = RcxSimBatch(with_sim(profile, command_latency_ms=40.0), [0], noise=False)
    drive(late, FORWARD, 7, 20)
    held = late.raw()[0].copy()
    late.step(forward, np.full((1, 2), 7), np.array([[0, 0]]))
    assert (abs(late.raw()[0] - held) <= 1).all() and (late.speed[0] == 0.0).all()


def test_a_sensor_that_updates_every_10_ms_shows_its_count_and_stops_its_wheel_only_then() -> None:
    # SPIKE at full power, ~917 ticks/s: 1.83 ticks per internal step of 2 ms, 10 steps a sample
    spike = instant_brake(load_profile("spike"))
    forward, full = np.full((1, 2), FORWARD), np.full((1, 2), spike.power_max)
    counted = {}
    for update in (0.0, 10.0):
        batch = RcxSimBatch(with_sim(spike, sensor_update_ms=update), [0], noise=False)
        for _ in range(20):
            batch.step(forward, full)
        before = batch.raw()[0].copy()
        batch.step(forward, full, np.array([[7, 3]]))
        counted[update] = abs(batch.raw()[0] - before).tolist()
    # every step: each wheel braked on its tick (plus the half step it travels as it stops)
    assert counted[0.0] == [8, 5]
    # every 5 steps: both seen past their ticks at the first update, 9.2 ticks on, braked there
    assert counted[10.0] == [10, 10]
    # a sample reads the count of the last update: at 30 ms, none in the first time base
    slow = RcxSimBatch(with_sim(spike, sensor_update_ms=30.0), [0], noise=False)
    shown = []
    for _ in range(3):
        slow.step(forward, full)
        shown.append((slow.raw()[0, 0], math.floor(slow.counted[0, 0])))
    assert shown[0][0] == 0 < shown[0][1]  # moved, not yet shown
    assert 0 < shown[1][0] < shown[1][1]  # the update 15 steps in, not the 20 steps' count
    assert shown[2][0] == shown[2][1]  # 30 steps: an update on the sample


def test_a_ddd_brakes_both_motors_when_the_two_counts_add_up() -> None:
    hilde = instant_brake(load_profile("hilde"))
    batch = RcxSimBatch(hilde, [0], noise=False)
    drive_primary = (np.array([[FORWARD, STOP]]), np.array([[5, 0]]))
    for _ in range(20):
        batch.step(*drive_primary)
    before = batch.raw()[0].copy()
    batch.step(*drive_primary, np.array([[7, 0]]))  # 7 ticks in all, whichever wheel counts them
    counted = abs(batch.raw()[0] - before)
    assert counted.sum() in (7, 8) and (batch.speed[0] == 0.0).all()


def test_a_late_command_counts_its_stop_after_from_its_own_sample() -> None:
    # realtime: the RCX applies the last command again when the next one is late
    sim = RcxSimCore(instant_brake(DIDI), 0, noise=False)
    run = MotorCommand(0, (MotorOutput("forward", 7), MotorOutput("forward", 7)))
    for _ in range(20):
        s = sim.step(msgspec.structs.replace(run, seq=sim.seq))
    limited = MotorCommand(s.seq, run.motors, stop_after=WheelPair(9, 9))
    sim.step(limited)
    sim.step(limited)  # the same command once more: only the rest of its 9 ticks
    end = sim.sample()
    assert (abs(end.ticks_left - s.ticks_left), abs(end.ticks_right - s.ticks_right)) == (9, 9)


def test_a_negative_stop_after_is_refused_and_changes_nothing() -> None:
    sim = RcxSimCore(DIDI, 0)
    bad = MotorCommand(0, (MotorOutput("forward", 3), MotorOutput("forward", 3)), stop_after=WheelPair(-1, 4))
    with pytest.raises(InvalidInput) as error:
        sim.step(bad)
    assert error.value.field == "stop_after" and "0" in error.value.rule
    assert sim.seq == 0 and sim.sample().ticks_left == 0


def test_a_stalled_motor_stops_its_wheel_and_the_robot_pivots_about_it() -> None:
    # fault injection: the left motor jams mid-run; the right wheel drives on, the left
    # sensor stops counting, and the axle midpoint moves on a circle of radius l/2 about the left wheel
    sim = RcxSimBatch(DIDI, [0], noise=False)
    drive = np.full((1, 2), FORWARD, dtype=np.int64)
    power = np.full((1, 2), 7, dtype=np.int64)
    for _ in range(5):
        sim.step(drive, power)
    sim.stalled[0, 0] = True
    held = sim.raw()[0, 0]
    x0, y0, t0 = float(sim.x[0]), float(sim.y[0]), float(sim.theta[0])
    for _ in range(10):
        counts = sim.step(drive, power)
    assert abs(int(counts[0, 0]) - int(held)) <= 1  # the left sensor stopped (within its last tick)
    assert abs(int(counts[0, 1])) > 40  # the right wheel drove on (DIDI counts backward)
    assert float(sim.theta[0]) - t0 > 0.5  # turned left, about the left wheel
    half = DIDI.axle_cm / 2.0
    pivot = (x0 - half * math.sin(t0), y0 + half * math.cos(t0))  # the left wheel's contact point
    # within the few ticks the left wheel still rolled while its speed fell to zero
    assert math.dist((float(sim.x[0]), float(sim.y[0])), pivot) == pytest.approx(half, abs=0.5)


def test_a_sagging_battery_slows_the_steady_speed_by_its_factor() -> None:
    fresh, tired = RcxSimBatch(DIDI, [0], noise=False), RcxSimBatch(DIDI, [0], noise=False)
    tired.sag(np.array([0.5]))
    drive = np.full((1, 2), FORWARD, dtype=np.int64)
    power = np.full((1, 2), 7, dtype=np.int64)
    for _ in range(40):  # far past the motor lag: the steady PPT1 speed times the battery
        fresh.step(drive, power)
        tired.step(drive, power)
    assert tired.speed[0, 0] == pytest.approx(0.5 * fresh.speed[0, 0], rel=1e-6)
