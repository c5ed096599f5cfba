"""The robot profile (report 3.3.1 `DriveParameters`, appendix A), as shipped in TOML files."""

from __future__ import annotations

from typing import Annotated, Literal

import msgspec

from schemas.common import NonNegativeFloat, NonNegativeInt, PositiveFloat, PositiveInt

ControllerName = Literal["lejon", "open-loop", "lejon2006", "ppt1"]
StopRule = Literal["tick", "sample"]
DriveType = Literal["dd", "ddd"]


class Pid(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Constants of the discrete drift PID (eq. 1.2.12)."""

    kp: float
    ki: float
    kd: float


class Ppt1(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Plant model v(p) = K_s [1 − (1 − T_v/T_1) e^{−p/T_1}] (eq. 1.3.4, table 1.6)."""

    t1: PositiveFloat
    tv: NonNegativeFloat
    ks: PositiveFloat
    ks_time_base_ms: PositiveInt = 200
    """K_s is measured per this period (DIDI: 15.3 ticks per 200 ms)."""


class Ports(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Where motors and rotation sensors plug in (appendix A); used by a hardware bridge."""

    motor_left: str = "C"
    motor_right: str = "A"
    sensor_left: str = "S3"
    sensor_right: str = "S1"


class Control(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """The `lejon` controller's model of its robot and its gains (`services/steerer/controllers/lejon.py`).

    Every model value is measurable with the robot's own rotation sensors, no ground truth needed:
    the controller must not know the simulator's `[sim]` table, only what a real robot can tell it.
    """

    motor_lag_ms: PositiveFloat = 300.0
    """Time constant of a wheel reaching the speed of a new power level. Measure: ticks per sample
    after a start from rest (63 % of the final speed)."""
    coast_ms: NonNegativeFloat = 79.0
    """Coasting after a brake grows with the speed v at the brake: ticks ≈ (v − coast_floor)·coast_ms.
    Measure: ticks counted after braking from two or more speeds."""
    coast_floor: NonNegativeFloat = 7.0
    """Speed (ticks/s) below which a braked wheel stops within its tick."""
    accel: PositiveFloat = 150.0
    """Acceleration of the speed reference from rest, ticks/s²: no faster than the motors follow,
    so the wheel that should go slower (a curve's inner) is not dragged along at full power."""
    lateral_gain: NonNegativeFloat = 0.1
    """Cross-track feedback, rad of heading per cm off the ideal path (before the atan)."""
    lateral_limit_deg: PositiveFloat = 15.0
    """The most the cross-track feedback turns the heading away from the path's."""
    heading_time_ms: PositiveFloat = 300.0
    """Time constant with which the heading loop steers a heading error out."""
    heading_damping: NonNegativeFloat = 1.0
    """Weight of the measured drift velocity (eq. 1.3.2) against the heading loop's: damps the
    overshoot of a heading that the motors' lag lets run on."""
    headroom: Annotated[float, msgspec.Meta(gt=0, le=1)] = 0.9
    """Cruise of a TRANSLATE or CURVE at this share of the level's speed, so that the heading loop
    can speed a wheel up as well as slow the other down."""
    lookahead_cm: PositiveFloat = 10.0
    """Within this distance of the target the heading loop fades out: the stop targets turn
    the last of the heading."""
    observer_gain: Annotated[float, msgspec.Meta(ge=0, le=1)] = 0.5
    """Weight of the measured ticks against the model's predicted speed, per sample."""


class MoveMentorSettings(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """MoveMentor (report 3.3.1): correction moves after a figure until its odometric end pose is
    within tolerance; None tolerances are the quantisation limits q_s and q_θ (eq. 1.2.9–1.2.10)."""

    enabled: bool = True
    max_moves: Annotated[int, msgspec.Meta(ge=0, le=10)] = 3
    tolerance_cm: PositiveFloat | None = None
    tolerance_deg: PositiveFloat | None = None


class SimParameters(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Physical parameters of the simulated robot (rcx-sim); every one measurable on a robot.

    Speeds and distances of a wheel are in ticks (TICKS# per wheel turn, eq. 1.2.5) unless the
    name says cm. The `*_sd` spreads are drawn once per robot from its own random stream; with
    noise off the robot is ideal (nominal geometry, matched motors, no play, slip or tick loss).
    """

    internal_step_ms: Annotated[float, msgspec.Meta(gt=0, le=5)] = 5.0
    """Integration step of the physics; a divisor of the time base is best."""
    command_latency_ms: NonNegativeFloat = 0.0
    """Time from a sample to the moment the motor outputs computed for it take effect: the
    brick reads the sensors, runs the steerer and sets the motors (LeJOS on the RCX interprets
    bytecode, which takes tens of ms); until then the previous outputs drive. At most one time
    base (more is clipped to it). Measure: log the sensor count at each sample and watch when a
    wheel commanded to stop stops counting, or time the steerer's loop on the brick."""
    battery: Annotated[float, msgspec.Meta(gt=0, le=1.5)] = 1.0
    """Battery level as a factor on every motor's torque, hence on the PPT1 steady-state speed
    (1.0 = the full battery of table 1.6). Measure: ticks per time base at a power level, divided
    by v(P) of eq. 1.3.4."""
    motor_lag_ms: PositiveFloat = 120.0
    """Time constant of the first-order lag with which a driven wheel reaches its PPT1 speed
    under load. Measure: ticks per sample after a start from rest (63 % of the final speed)."""
    brake_decel: PositiveFloat = 700.0
    """Constant part of the deceleration of a wheel with its motor braked (mode stop), in
    ticks/s² (friction and the brake's constant torque). Alone it sets the coasting after a
    stop, s = v²/(2a); with `brake_time_constant_ms` both act (DIDI: about 3 ticks after a
    ROTATE, the 2006 report's 4.2.2). Measure: coasting ticks after a stop from a known speed."""
    brake_time_constant_ms: NonNegativeFloat = 0.0
    """The braked motor's back-EMF brake: a short-circuited DC motor brakes with a torque
    proportional to its speed, so on top of `brake_decel` the speed decays as e^{−t/τ}; strong
    at full speed, weak when slow (the coasting grows ∝ v, not v²). 0 = none. Measure: coasting
    ticks after a stop from two or more speeds; s ≈ v·τ for the part that grows linearly."""
    float_decel: PositiveFloat = 150.0
    """Deceleration of a wheel with its motor floating, in ticks/s² (rolling friction only).
    Measure like `brake_decel`, floating the motors instead."""
    turn_speed_factor: Annotated[float, msgspec.Meta(gt=0, le=1)] = 1.0
    """Steady speed of the wheels in a point rotation relative to straight driving at the same
    power: the tyres scrub and the caster swivels, which loads the motors. Curves interpolate by
    |v_r − v_l| / (|v_r| + |v_l|). Measure: ticks per time base in a ROTATE vs a TRANSLATE."""
    rolling_diameter_scale: PositiveFloat = 1.0
    """Effective rolling diameter under load / nominal wheel diameter (tyre compression, seed
    1.2.3). Measure: distance travelled per wheel turn on the floor."""
    axle_scale: PositiveFloat = 1.0
    """Effective axle (distance of the contact points, E_b) / nominal axle. Measure: heading
    change of many point rotations against the ticks counted."""
    motor_gain_mismatch: float = 0.0
    """This robot's right motor gain / left motor gain − 1 (one robot's motors differ by a fixed
    amount, the 2006 report's 2.1.1). Measure: ticks of each wheel at the same power, wheels off the floor."""
    motor_gain_sd: NonNegativeFloat = 0.0
    """Relative spread of a motor's torque (speed) gain from robot to robot, motor to motor."""
    wheel_diameter_sd: NonNegativeFloat = 0.0
    """Relative spread of the left/right diameter mismatch E_d = d_r/d_l − 1."""
    axle_sd: NonNegativeFloat = 0.0
    """Relative spread of the effective axle from robot to robot."""
    backlash_ticks: NonNegativeFloat = 0.0
    """Gear play between wheel and rotation sensor, in ticks: the wheel turns this far after a
    reversal before the sensor follows; the sensor starts at a random point of the play.
    Measure: rock a wheel by hand and watch the count."""
    slip_sd: NonNegativeFloat = 0.0
    """Slip noise: standard deviation of a wheel's ground travel per √cm of travel, in cm/√cm
    (a random walk: 0.05 gives 1 cm after 400 cm). Measure: spread of repeated straight runs."""
    sensor_update_ms: NonNegativeFloat = 0.0
    """How often a wheel's sensor updates the count it shows, in ms; 0: every internal step. The
    counts a sample reads, and the count at which the brick brakes a wheel `stop_after` ticks on,
    change only then: a SPIKE or Technic motor's sensor updates at 100 Hz (LEGO's motor fact
    sheets), so its stop comes up to 10 ms (~10 ticks at full speed) late. Measure: the position
    stream at a select rate faster than the sensor steps in time."""
    sensor_max_rate: PositiveFloat = 1.0e9
    """Highest sensor-shaft rate the RCX counts, in ticks/s; beyond it counts are lost (the 2006
    report's 4.1: lost ticks above a 1:2 gear). Measure: spin the wheel free at known speed."""


FigureEnd = Literal["each", "first", "reference", "sum"]
BelowPowerMin = Literal["float", "clamp"]
LevelTie = Literal["lowest", "highest"]
Odometry2006 = Literal["arc", "seed"]
Setpoint2006 = Literal["ideal", "levels"]


class Steerer2006(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """How the 2006 Steerer set up, steered and ended a figure where the report leaves it open:
    read by the `lejon2006` controller only (docs/tools/calibrate.md). The defaults are this
    project's first reading; the reading that drives curves like table 4.5 is
    `lejon_bus/profiles/didi2006.toml`. The figure end, the levels and the tie apply to a DD (a
    DDD steers its secondary motor and brakes both at the summed targets)."""

    figure_end: FigureEnd = "each"
    """`each`: a wheel is braked at its own target ticks, the figure ends when both are; `first`:
    both motors are braked on the first sample that shows a wheel at its target ("bei
    Übereinstimmung der gemessenen Ticks mit den Zielticks ist die Figur beendet ... Die Bewegung
    wird gestoppt", the 2006 report's 3.1, 3.3.4); `reference`: both motors are braked on the first sample
    that shows the reference wheel, the one Algorithm 1 does not regulate (the right for v_d* >= 0,
    the left for v_d* < 0), at its target: the outer wheel of a curve, the right of a TRANSLATE;
    `sum`: both motors are braked on the first sample that shows the summed ticks at the summed
    targets (what a DDD does; under the `tick` stop rule the sample brakes them, not the brick)."""
    below_power_min: BelowPowerMin = "float"
    """What Algorithm 1 does with a level below power_min: `float` the motor for the time base, or
    `clamp` it to power_min (table 1.2 knows the levels 0..7 only, and LeJOS still turns the motor
    at power 0: footnote 8 of 1.3.4; so at P0 the inner wheel of a curve cannot be slowed, 4.2.3)."""
    level_tie: LevelTie = "lowest"
    """The inner wheel's set-up level of a CURVE, argmin_P |v(P) − v_l| (1.3.3), when several levels
    share the nearest speed (DIDI's vector 1, 3, 5, 5, 6, 6, 6, 6): the lowest or the highest one
    (at most P_max)."""
    odometry: Odometry2006 = "arc"
    """The pose the steerer computes (B): exact arcs, or 1.3.2 as printed (x += ds·cos θ(n), with
    the heading after the step)."""
    timer_overhead_ms: NonNegativeInt = 0
    """The time the Steerer's `timedOut` took on the RCX. The LeJOS Timer sleeps its delay after
    each call, so the 2006 Steerer sampled every time_base_ms + this: the simulated robot runs
    that long between samples under `lejon2006` (in process: simulate, calibrate, eval, fit), while
    the drift setpoint stays in the velocity vector's ticks per time base."""
    setpoint: Setpoint2006 = "ideal"
    """A CURVE's drift setpoint v_d* (eq. 1.3.2): `ideal`, v_outer · (1 − ratio of eq. 1.3.1);
    `levels`, v(P_outer) − v(P_inner) from the velocity vector at the set-up levels (after
    `level_tie`), what a Steerer that only knew the levels' speeds could compute (Algorithm 1).
    At P0 both wheels are set up at P0 and v_d* = 0; DIDI at P4..P7 with the tie to P3: 6 − 5 = 1.
    A TRANSLATE or ROTATE is set up at equal levels: v_d* = 0 (no per-wheel TPC correction)."""


class DriveParameters(msgspec.Struct, frozen=True, forbid_unknown_fields=True):
    """Everything lejON needs to know about one robot."""

    name: str
    drive: DriveType
    ticks_nominal: PositiveInt
    """TICKS nominal of the rotation sensor per turn of its shaft (report 1.2.2)."""
    axle_cm: PositiveFloat
    """l: distance between the wheels' contact points."""
    wheel_diameter_cm: PositiveFloat
    gear_teeth: tuple[PositiveInt, PositiveInt]
    """N:M gear from wheel axle to sensor shaft; N_G = N/M (eq. 1.2.5)."""
    sensors_count_backward: bool
    motors_reversed: bool
    """True when wheels and motors rotate in opposite directions (appendix A)."""
    time_base_ms: PositiveInt
    max_ticks_per_time_base: PositiveInt
    power_min: NonNegativeInt
    power_max: PositiveInt
    velocity_vector: list[NonNegativeFloat]
    """Ticks per time base at each power level power_min..power_max (report 4.1, listing A.1)."""
    pid: Pid
    ppt1: Ppt1
    controller: ControllerName = "lejon"
    stop: StopRule = "tick"
    """How a wheel stops at its target: `tick`, the brick brakes it on the target tick (each motor
    command carries the ticks left, `stop_after`); `sample`, the steerer brakes it on the first
    sample at or past the target, up to one time base's ticks late (the 2006 Steerer's timer;
    for a bridge whose brick cannot count to a limit by itself)."""
    wheel_diameter_left_cm: PositiveFloat | None = None
    """What the navigator takes the left wheel's diameter to be (UMBmark's correction of E_d);
    None: `wheel_diameter_cm`. Odometry and figure planning only: the simulated robot's wheels
    are the nominal ones with their `[sim]` draws."""
    wheel_diameter_right_cm: PositiveFloat | None = None
    """The same for the right wheel."""
    axle_effective_cm: PositiveFloat | None = None
    """What the navigator takes the axle to be (UMBmark's correction of E_b); None: `axle_cm`."""
    counter_max: PositiveInt = 32767
    """Largest count the rotation sensor's counter holds (the RCX's is a signed 16-bit word;
    NXT/EV3 tacho counts are 32-bit): no figure may ask one wheel for more ticks than this
    (`lejon_bus.ranges`)."""
    ports: Ports = Ports()
    control: Control = Control()
    movementor: MoveMentorSettings = MoveMentorSettings()
    sim: SimParameters = SimParameters()
    steerer2006: Steerer2006 = Steerer2006()

    def __post_init__(self) -> None:
        if not self.name:
            raise ValueError("name: must not be empty")
        if self.power_max <= self.power_min:
            raise ValueError("power_max: must be greater than power_min")
        levels = self.power_max - self.power_min + 1
        if len(self.velocity_vector) != levels:
            raise ValueError(
                f"velocity_vector: must have one entry per power level "
                f"({levels} for {self.power_min}..{self.power_max}), got {len(self.velocity_vector)}"
            )
        if any(b < a for a, b in zip(self.velocity_vector, self.velocity_vector[1:], strict=False)):
            raise ValueError("velocity_vector: must not decrease with the power level")
        if max(self.velocity_vector) <= 0:
            raise ValueError("velocity_vector: must have a positive entry")
