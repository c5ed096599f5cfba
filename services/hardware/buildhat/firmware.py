"""The fake Build HAT's firmware, pure: command lines in, reply and stream lines out, time given.

It interprets the HAT's plain-text command protocol as the firmware does (PROTOCOL, cited by
command beside each rule) for the commands a host driving two motors sends, and drives the two
motors with the simulated robot's physics (`RcxSimCore`), stepped every 2 ms, so that a command
takes effect within 2 ms, while the motors' sensors update every 10 ms: the SPIKE/Technic motors'
sensors update at 100 Hz (LEGO's motor fact sheets), so the HAT cannot report faster.

What the real firmware does when its host goes away is modelled as it is: nothing. There is no
host watchdog in PROTOCOL; a motor keeps its last setpoint until a command changes it (a public
bench log of a HAT under `kill -9` of its host program found the same: the wheels still turned at
full speed 3 s later). Only a `set pulse` setpoint ends by itself (PROTOCOL `set`), which is what
the bridge uses as the HAT's own stop (`services/hardware/buildhat/device.py`).

Not modelled, answered `Error` like an unknown command (a host relying on them fails loudly
here, where the real firmware would accept them): `pid`, `pid_diff`, the `set` waveforms other
than a constant and `pulse` (ramp, square, sine, triangle), `write1`/`write2`, `debug`,
`signature`, `reboot`, `help`. Echo starts off here; the library turns it off anyway.
"""

from __future__ import annotations

import math
import random
from dataclasses import dataclass, field
from typing import Literal

import msgspec

from lejon_bus.errors import InvalidInput
from schemas.profile import DriveParameters
from schemas.rcx import MotorCommand, MotorMode, MotorOutput, TruthPose
from services.rcx_sim.core import RcxSimCore

STEP_S = 0.010
"""The sensors' update and the fastest report: the motors' sensors update at 100 Hz."""
PHYSICS_S = 0.002
"""The physics' step: a command takes effect within it (the HAT's PWM follows a `set` at once)."""
SENSOR_STEPS = round(STEP_S / PHYSICS_S)
PORTS = 4
"""PROTOCOL: ports 0..3 (A..D on the board)."""
MEDIUM_ANGULAR = 0x30
"""LPF2 type id of the SPIKE Prime medium angular motor (45603), the driving base's wheel motor
(LIBRARY `devices.Device._device_names`: 48 "Medium Angular Motor (Cyan)")."""
FIRMWARE_DATE = "2025-01-22T16:41:57+00:00"
INT32 = 2**32


def wrap_int32(value: int) -> int:
    """The firmware's position counter is a signed 32-bit integer: it wraps, it does not saturate."""
    return (value + 2**31) % INT32 - 2**31


@dataclass
class Setpoint:
    """PROTOCOL `set`: a constant, or `pulse <during> <after> <length> 0`: `during` for `length`
    seconds from the command, then `after`, and the HAT reports `P<n>: pulse done`."""

    value: float = 0.0
    after: float = 0.0
    ends_at: float = math.inf
    pulse: bool = False

    def at(self, now: float) -> float:
        return self.value if now < self.ends_at else self.after


@dataclass
class Port:
    """One of the HAT's four ports and what the host configured on it."""

    typeid: int | None
    """LPF2 type id of the device plugged in; None: nothing."""
    wheel: int | None = None
    """Which wheel of the simulated robot this motor drives (0 left, 1 right)."""
    sign: int = 1
    """-1: the motor is mounted mirrored, its shaft turns backward when its wheel rolls forward."""
    controller: Literal["coast", "pwm"] = "coast"
    """PROTOCOL `coast`: the driver floats (high impedance), the state after power-on;
    `pwm`: the setpoint is the driver's duty, −1..+1."""
    setpoint: Setpoint = field(default_factory=Setpoint)
    plimit: float = 0.1
    """PROTOCOL `plimit`: the drive power limit, 0.1 until the host raises it (per port with
    `port_plimit`, LIBRARY `motors.Motor.plimit`)."""
    pwmparams: tuple[float, float] = (0.0, 0.0)
    """PROTOCOL `pwmparams <pwmthresh> <minpwm>`: stored; the fast/slow decay switch is not modelled."""
    combi: dict[int, list[int]] = field(default_factory=dict)
    """PROTOCOL `combi <index> <mode> <offset> ...`: the modes of each configured combi index."""
    selected: tuple[str, int] | None = None
    """PROTOCOL `select`: ("C", combi index) or ("M", mode) streaming; None: nothing."""
    selrate_s: float = STEP_S
    """PROTOCOL `selrate <ms>`: the period of the reports."""
    next_report: float = 0.0
    once: bool = False
    """PROTOCOL `selonce`: report the selection once, then stop."""


class HatFirmware:
    """The command interpreter of one HAT with two motors on the robot's wheels."""

    def __init__(
        self,
        profile: DriveParameters,
        *,
        version: int,
        seed: int = 0,
        noise: bool = True,
        mirrored: Literal["left", "right", "none"] = "left",
        typeid: int = MEDIUM_ANGULAR,
        initial_position: int = 0,
        vin: float = 8.1,
        start: float = 0.0,
    ) -> None:
        """`version`: what `version` answers (the library uploads its own firmware unless it matches);
        `mirrored`: the wheel whose motor faces the other way (a driving base's two motors face
        outward, so one turns backward for forward: Pybricks' DriveBase example, left);
        `initial_position`: the wheels' counts at power-on (a mirrored motor's POS is its negative):
        a counter near its wrap, for tests."""
        self.version = version
        self.vin = vin
        self.echo = False
        self.port = 0
        self.ports = [Port(None) for _ in range(PORTS)]
        wheels = {_port_index(profile.ports.motor_left): 0, _port_index(profile.ports.motor_right): 1}
        for index, wheel in wheels.items():
            sign = -1 if (mirrored, wheel) in (("left", 0), ("right", 1)) else 1
            self.ports[index] = Port(typeid, wheel=wheel, sign=sign)
        physics = msgspec.structs.replace(  # the sensors' 100 Hz are this firmware's own (STEP_S)
            profile,
            time_base_ms=round(PHYSICS_S * 1000),
            sim=msgspec.structs.replace(profile.sim, sensor_update_ms=0.0),
        )
        self.core = RcxSimCore(physics, seed=seed, noise=noise)
        self._initial = initial_position
        self._apos0 = [random.Random(seed * 7 + i).randrange(-180, 180) for i in range(PORTS)]
        self._counts = (0, 0)
        self._speeds = (0.0, 0.0)
        self.time = start
        """The physics has run up to here (a multiple of PHYSICS_S from `start`)."""
        self._steps = 0
        self._latched = (0, 0)
        """The counts at the last sensor update, from which the speeds come."""
        self.unsupported: list[str] = []
        """Commands answered `Error` because the fake does not model them (for a test to show)."""

    # -- the motors ------------------------------------------------------------------------------
    def position(self, index: int) -> int:
        """PROTOCOL mode 2 POS of a motor port: its shaft's cumulative degrees."""
        p = self.ports[index]
        if p.wheel is None:
            return 0
        return wrap_int32(p.sign * (self._initial + self._counts[p.wheel]))

    def _values(self, index: int, mode: int) -> int:
        """A motor mode's value: 0 POWER (% duty), 1 SPEED (% of ~1000 °/s: °/s ÷ 10, as a HAT
        reads), 2 POS (°), 3 APOS (°, −180..179)."""
        p = self.ports[index]
        if mode == 0:
            return round(100 * self._duty(p, self.time))
        if mode == 1:
            return 0 if p.wheel is None else round(p.sign * self._speeds[p.wheel] / 10.0)
        if mode == 2:
            return self.position(index)
        if mode == 3:
            return (self.position(index) - p.sign * self._initial + self._apos0[index] + 180) % 360 - 180
        raise InvalidInput(f"ports[{index}].mode", f"mode {mode} is not one a motor streams here (0..3)")

    def _duty(self, p: Port, now: float) -> float:
        """The driver's output: the setpoint clipped to ±1, times the power limit (PROTOCOL `plimit`)."""
        if p.controller == "coast":
            return 0.0
        return max(-1.0, min(1.0, p.setpoint.at(now))) * p.plimit

    def _output(self, p: Port, now: float) -> MotorOutput:
        """The wheel's motor output for the physics: coast floats; a zero duty in pwm holds both
        motor terminals at the same level, which brakes (PROTOCOL keeps `coast`, high impedance,
        as the separate state; that a zero duty shorts the winding is this model's reading)."""
        if p.controller == "coast":
            return MotorOutput("float")
        duty = self._duty(p, now) * p.sign
        power_max = self.core.profile.power_max
        level = min(power_max, round(abs(duty) * power_max))
        if level == 0:
            return MotorOutput("stop")
        mode: MotorMode = "forward" if duty > 0 else "backward"
        return MotorOutput(mode, level)

    def advance(self, now: float) -> list[str]:
        """Run the physics up to `now` in 2 ms steps, the sensors updating every 10 ms; the report
        and event lines due on the way."""
        lines: list[str] = []
        while self.time + PHYSICS_S <= now + 1e-9:
            step_start = self.time
            self.time = round(self.time + PHYSICS_S, 9)
            outputs = [MotorOutput("float"), MotorOutput("float")]
            for p in self.ports:
                if p.wheel is not None:
                    outputs[p.wheel] = self._output(p, step_start)
            self.core.step(MotorCommand(self.core.seq, (outputs[0], outputs[1])))
            self._steps += 1
            for index, p in enumerate(self.ports):
                if p.setpoint.pulse and p.setpoint.ends_at <= self.time:
                    p.setpoint = Setpoint(p.setpoint.after)
                    lines.append(f"P{index}: pulse done")  # PROTOCOL `set pulse`; LIBRARY BuildHAT.PULSEDONE
            if self._steps % SENSOR_STEPS:
                continue
            sample = self.core.sample()
            before, self._counts = self._counts, (sample.ticks_left, sample.ticks_right)
            self._speeds = ((self._counts[0] - before[0]) / STEP_S, (self._counts[1] - before[1]) / STEP_S)
            for index, p in enumerate(self.ports):
                lines.extend(self._report(index, p))
        return lines

    def _report(self, index: int, p: Port) -> list[str]:
        """PROTOCOL `select`: `P<port>C<index>: v v v` for a combi, `P<port>M<mode>: v` for a mode,
        every `selrate` ms (LIBRARY `serinterface.BuildHAT.loop` parses both forms)."""
        if p.selected is None or p.typeid is None or self.time + 1e-9 < p.next_report:
            return []
        kind, which = p.selected
        modes = p.combi.get(which, []) if kind == "C" else [which]
        if not modes:
            return []
        p.next_report = self.time + max(p.selrate_s, STEP_S) - 1e-9
        values = " ".join(f"{self._values(index, m):+d}" for m in modes)
        if p.once:
            p.selected, p.once = None, False
        return [f"P{index}{kind}{which}: {values}"]

    def truth(self) -> TruthPose:
        return self.core.truth()

    # -- the command line ------------------------------------------------------------------------
    def command(self, line: str, now: float) -> list[str]:
        """One line from the host (commands separated by `;`, PROTOCOL "Command syntax"), as the
        firmware executes it at `now`; the reply lines."""
        replies = self.advance(now)
        if self.echo:
            replies.append(line)
        for part in line.split(";"):
            words = part.split()
            if words:
                replies.extend(self._execute(words[0], words[1:], now))
        return replies

    def _execute(self, name: str, args: list[str], now: float) -> list[str]:
        p = self.ports[self.port]
        try:
            if name == "version":  # PROTOCOL `version`; LIBRARY BuildHAT.FIRMWARE, compared to data/version
                return [f"Firmware version: {self.version} {FIRMWARE_DATE}"]
            if name == "port":  # PROTOCOL `port <n>`: the current port for the commands that follow
                index = int(args[0])
                if not 0 <= index < PORTS:
                    return ["Error"]
                self.port = index
            elif name == "echo":  # PROTOCOL `echo <0|1>`
                self.echo = args[0] != "0"
            elif name == "list":  # PROTOCOL `list`: one entry per port
                return [line for index in range(PORTS) for line in self._list(index)]
            elif name == "vin":  # PROTOCOL `vin`: "<volts> V"; LIBRARY Hat.get_vin parses it
                return [f"{self.vin:.2f} V"]
            elif name == "coast":  # PROTOCOL `coast`: the current port's driver to high impedance
                p.controller = "coast"
            elif name == "pwm":  # PROTOCOL `pwm`: the current port's controller to direct PWM
                p.controller = "pwm"
            elif name in ("off", "on"):  # PROTOCOL: `off` = `pwm ; set 0`, `on` = `pwm ; set 1`
                p.controller, p.setpoint = "pwm", Setpoint(0.0 if name == "off" else 1.0)
            elif name == "set":
                return self._set(p, args, now)
            elif name in ("plimit", "port_plimit"):  # PROTOCOL `plimit`; LIBRARY Motor.plimit (per port)
                limit = float(args[0])
                if not 0.0 <= limit <= 1.0:
                    return ["Error"]
                for q in self.ports if name == "plimit" else [p]:
                    q.plimit = limit
            elif name == "pwmparams":  # LIBRARY Motor.pwmparams: `pwmparams <pwmthresh> <minpwm>`
                p.pwmparams = (float(args[0]), float(args[1]))
            elif name == "combi":  # PROTOCOL `combi <index> [<mode> <offset>]...`; none: deconfigure
                index = int(args[0])
                pairs = [int(a) for a in args[1:]]
                if pairs:
                    p.combi[index] = pairs[0::2]
                else:
                    p.combi.pop(index, None)
            elif name in ("select", "selonce"):  # PROTOCOL `select [<mode>]`: no mode stops the stream
                if not args:
                    p.selected = None
                else:
                    which = int(args[0])
                    p.selected = ("C", which) if which in p.combi else ("M", which)
                    p.next_report, p.once = now, name == "selonce"
            elif name == "selrate":  # PROTOCOL `selrate <ms>`: the period of the current port's reports
                p.selrate_s = max(0.0, float(args[0])) / 1000.0
            elif name in ("clear_faults", "ledmode"):  # PROTOCOL: accepted, nothing to model
                pass
            else:
                self.unsupported.append(name)
                return ["Error"]  # the firmware's answer to what it does not know (a bench log)
        except (IndexError, ValueError):
            return ["Error"]
        return []

    def _set(self, p: Port, args: list[str], now: float) -> list[str]:
        """PROTOCOL `set <value>` or `set pulse <during> <after> <length> 0`."""
        if args and args[0] == "pulse":
            during, after, length = float(args[1]), float(args[2]), float(args[3])
            p.setpoint = Setpoint(during, after, now + length, pulse=True)
        elif args and args[0][:1] in "+-.0123456789":
            p.setpoint = Setpoint(float(args[0]))
        else:
            self.unsupported.append(f"set {args[0] if args else ''}".strip())
            return ["Error"]
        return []

    def _list(self, index: int) -> list[str]:
        """PROTOCOL `list`: the header line LIBRARY `serinterface.BuildHAT.loop` counts (four of
        them end `Hat()`'s start-up), then the device's type and modes."""
        p = self.ports[index]
        if p.typeid is None:
            return [f"P{index}: no device detected"]
        return [
            f"P{index}: connected to active ID {p.typeid:02X}",
            f"type {p.typeid:02X}",
            "nmodes =5",
            "nview  =3",
            "baud   =115200",
            "hwver  =00000004",
            "swver  =10000000",
            "  M0 POWER SI = PCT",
            "  M1 SPEED SI = PCT",
            "  M2 POS SI = DEG",
            "  M3 APOS SI = DEG",
            "  M4 CALIB SI = CAL",
            "  M5 STATS SI = MIN",
        ]


def _port_index(name: str) -> int:
    """A profile's port name (A..D) as the HAT's port number."""
    if len(name) != 1 or not "A" <= name <= "D":
        raise InvalidInput("ports", f"a Build HAT port is one of A, B, C, D, got {name!r}")
    return ord(name) - ord("A")
