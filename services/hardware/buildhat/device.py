"""The Build HAT bridge's device: two motors through the `buildhat` library, on the Pi beside them.

- Start: `Hat(device=path)` does the library's handshake (`version`, then `list`), then
  `Motor(port)` for the profile's two ports, each in the combi of SPEED, POS and APOS the library
  selects (LIBRARY `motors.Motor.__init__`: `combi 0 1 0 2 0 3 0 ; select 0 ; selrate 10`), with
  its power limit raised to 1 so that a level's duty is level / power_max.
- Counts: the HAT streams each motor's line every 10 ms by itself (PROTOCOL `select`,
  `selrate`); the library hands every line to a callback (LIBRARY `devices.Device.callback`),
  which keeps the newest position and the host time it arrived. Reading the counts costs no
  serial round trip and polls nothing: `read_counts` takes the newest pair.
- Power: direct PWM (PROTOCOL `pwm`), duty = ±level / power_max; `stop` is a zero duty (the
  driver holds both terminals: a brake), `float` is PROTOCOL `coast` (high impedance).
- The HAT's own stop: the HAT has no host watchdog (PROTOCOL has none; a motor keeps its last
  setpoint). A driven motor's duty is therefore sent as PROTOCOL `set pulse <duty> 0 <T> 0`: the
  duty for T seconds, then zero (a brake), unless the next cycle renews it. T is a few time
  bases, so whatever happens to the Pi, the bridge or the link, the HAT brakes within T.
- `stop_after`: the HAT cannot count to a limit in PWM mode, so the callback that receives each
  position line brakes a wheel on the first line at or past its limit: within one report
  (10 ms) and the link's delay, ~10 ticks at full speed.

Where the library is awkward, and what is done about it (each is said again where it is done):
one HAT per process through a class-level singleton, which a closed HAT leaves behind (reset
here); `Hat()` waits without a timeout for the `list` answer (run in a thread with one); a
`P<n>: pulse done` the library did not ask for kills its reader thread (a pending future is kept
ready); it serialises no writes between threads (a lock here); its stream lines carry no time
(stamped on arrival). A firmware version other than its own makes it reset the HAT through GPIO
(gpiozero, pins 4 and 22) and upload the firmware: on a Pi that is the normal first start after
power-up (the firmware lives in the HAT's RAM); the fake HAT answers the library's own version.
"""

from __future__ import annotations

import concurrent.futures
import logging
import threading
import time
from collections import deque
from typing import Any, Literal

from lejon_bus.errors import InvalidInput
from schemas.common import WheelPair
from schemas.profile import DriveParameters, Ports
from schemas.rcx import MotorOutput
from services.hardware.buildhat.fake_hat import library_firmware_version
from services.hardware.contract import DeviceError, DeviceInfo, Reading

log = logging.getLogger("lejon.buildhat")

DEFAULT_DEVICE = "/dev/serial0"
"""The Pi's UART on the GPIO header, where the HAT sits (LIBRARY `serinterface.BuildHAT`)."""
OPEN_TIMEOUT_S = 40.0
"""`Hat()` gives up after six unanswered `version`s, 5 s each (LIBRARY); a firmware upload takes
~16 s on a Pi. Past this the HAT is not there."""
PULSE_TIME_BASES = 4
"""T of the HAT's own stop, in time bases: a cycle late by less than this goes unnoticed."""
STREAM_TIMEOUT_REPORTS = 10
"""The link is lost when no position line came for this many report periods (100 ms)."""
REPORT_S = 0.010
DEAD_S = 0.005
"""The brake's dead time: a position line's way from the HAT to the callback (its ~2 ms on the
wire at 115200 baud, the HAT's and the library's handling) plus the brake command's way back
(~2 ms on the wire)."""
PHASE_REPORTS = 64
"""The HAT's 10 ms grid is found again over this many reports (0.64 s; a crystal's drift is
microseconds in that time)."""
PAIR_S = 0.006
"""The two motors' lines of one report arrive within this of each other (a line is ~2 ms on the wire)."""


def hat_port(name: str, field: str) -> int:
    """A profile's port name as the HAT's port number."""
    if len(name) != 1 or not "A" <= name <= "D":
        raise InvalidInput(field, f"a Build HAT port is one of A, B, C, D, got {name!r}")
    return ord(name) - ord("A")


class BuildHatDevice:
    """Two motors of a Build HAT as one robot's wheels (a `WheelDevice`: one thread calls it; the
    library's callback thread feeds it positions)."""

    limit_brakes = True
    """It brakes a wheel at its limit itself, on (or timed between) the 10 ms position lines."""

    def __init__(
        self,
        profile: DriveParameters,
        device: str = DEFAULT_DEVICE,
        *,
        mirrored: Literal["left", "right", "none"] = "left",
        pulse_s: float | None = None,
        open_timeout_s: float = OPEN_TIMEOUT_S,
    ) -> None:
        """`mirrored`: the wheel whose motor faces the other way, so that its shaft turns
        backward when the wheel rolls forward (a driving base's two identical motors face
        outward; the left one in Pybricks' DriveBase example). Its duty and its count are negated
        here, as part of the device as it is built: the profile's `motors_reversed` and
        `sensors_count_backward` (both wheels at once, the steerer's business) cannot say it.
        `pulse_s`: T of the HAT's own stop (default PULSE_TIME_BASES time bases); 0 sends plain
        duties, which the HAT holds for ever without a host (only to measure what the stop is worth)."""
        self.profile = profile
        self.device = device
        self.signs = (-1 if mirrored == "left" else 1, -1 if mirrored == "right" else 1)
        self.pulse_s = pulse_s if pulse_s is not None else PULSE_TIME_BASES * profile.time_base_ms / 1000.0
        self.open_timeout_s = open_timeout_s
        self.ports = (0, 1)
        self._lock = threading.Lock()
        """Guards the positions (written by the library's callback thread) and every write."""
        self._positions: list[int | None] = [None, None]
        self._positions_before: list[tuple[int, float] | None] = [None, None]
        """Per wheel: its previous line's count and arrival, for its speed."""
        self._arrived = [0.0, 0.0]
        self._paired = [True, True]
        """Per wheel: its newest line already went into a pair."""
        self._pairs: deque[tuple[float, int, int]] = deque(maxlen=16)
        """Both motors' lines of one report (when the HAT measured them, left, right), newest last."""
        self._lines = [0, 0]
        """Per wheel: position lines received."""
        self._phases: deque[float] = deque(maxlen=PHASE_REPORTS)
        self._lags: deque[float] = deque(maxlen=8)
        """Arrival − grid time of the last pairs: all large, and the grid has moved."""
        """Arrival − report index × 10 ms of the recent pairs: their least is the HAT's grid."""
        self.reports = 0
        """Position lines received, both motors (200 a second when all is well)."""
        self._limits: list[int | None] = [None, None]
        """Per wheel: how many ticks past `_since` the callback brakes it, or None."""
        self._since = [0, 0]
        self._braked = [True, True]
        self._at_limit = [False, False]
        """Per wheel: braked by its limit; a renewed command to the same target keeps it braked."""
        self._generation = [0, 0]
        """Per wheel: bumped when a command moves the target, so that a timed brake for the old
        one does nothing."""
        self._speed: list[float | None] = [None, None]
        """Per wheel: ticks/s from its last two lines (10 ms apart on the HAT's clock)."""
        self.braked_on: list[int | None] = [None, None]
        """Per wheel: the count of the newest line when its limit braked it (what the decision saw;
        the wheel itself goes on for the brake's dead time and its coast)."""
        self._sent = ["", ""]
        self._hat: Any = None
        self._motors: list[Any] = []
        self._handlers: list[_Reports] = []

    # -- start and stop --------------------------------------------------------------------------
    def open(self, ports: Ports) -> DeviceInfo:
        """The library's handshake and the two motors; refuses ports that do not fit the HAT."""
        self.ports = _check_ports(ports)
        from buildhat import Hat, Motor  # the library imports gpiozero and pyserial: only a bridge pays it
        from buildhat.devices import Device

        if Device._instance is not None:  # the library's singleton: one HAT per process
            raise DeviceError("a Build HAT is already open in this process")
        pool = concurrent.futures.ThreadPoolExecutor(1, thread_name_prefix="buildhat-open")
        try:  # Hat() waits for the `list` answer without a timeout (LIBRARY BuildHAT.__init__)
            self._hat = pool.submit(Hat, device=self.device).result(timeout=self.open_timeout_s)
        except concurrent.futures.TimeoutError:
            raise DeviceError(
                f"no Build HAT answered on {self.device} within {self.open_timeout_s:g} s: is it on "
                "the header, powered (8 V barrel), and the serial port enabled (raspi-config)?"
            ) from None
        except Exception as error:  # BuildHATError("HAT not found"), SerialException (no such path)
            _forget_hat()
            raise DeviceError(f"no Build HAT on {self.device}: {error}") from error
        finally:
            pool.shutdown(wait=False)
        found = self._hat.get()
        for side, port in zip(("left", "right"), self.ports, strict=True):
            name = chr(ord("A") + port)
            if found[name]["name"] != "Motor":
                what = found[name]["description"] or "nothing"
                self.close()
                raise InvalidInput(
                    f"ports.motor_{side}",
                    f"the Build HAT has {what} on port {name}, not a motor with an encoder",
                )
        for wheel, port in enumerate(self.ports):
            motor = Motor(chr(ord("A") + port))
            motor.plimit(1.0)  # LIBRARY Motor.__init__ leaves 0.7: a level's duty is level / power_max
            handler = _Reports(self, wheel)  # the library keeps only a weak reference to a bound method
            self._handlers.append(handler)
            motor.callback(handler.on_report)  # every position line, from the library's callback thread
            self._motors.append(motor)
        log.info("Build HAT on %s: motors on %s", self.device, ", ".join(chr(65 + p) for p in self.ports))
        return DeviceInfo(
            kind="Build HAT",
            name=" + ".join(found[chr(65 + p)]["description"] for p in self.ports),
            firmware=str(library_firmware_version()),  # it answered this, or the library uploaded it
            battery_mv=round(1000 * float(self._hat.get_vin())),
            motor_ports=("A", "B", "C", "D"),
            counter_max=2**31 - 1,
            transport=f"serial {self.device}",
        )

    def describe(self) -> dict[str, str]:
        """Each HAT port (A..D) and what is plugged in (the library's names), for a person wiring."""
        return {
            name: (info["description"] or "nothing")
            + (f" (type {info['typeid']})" if info["typeid"] >= 0 else "")
            for name, info in self._hat.get().items()
        }

    def keep_alive(self) -> None:
        """The HAT does not sleep: nothing to do."""

    def close(self) -> None:
        """Brake both motors, stop their streams and give the serial port back (idempotent)."""
        from buildhat.devices import Device

        hat = Device._instance
        if hat is None:
            return
        for wheel, motor in enumerate(self._motors):
            try:
                motor.callback(None)  # PROTOCOL `select` without a mode: the stream stops
                self._write(f"port {self.ports[wheel]} ; pwm ; set 0")
            except Exception as error:  # a link already gone: nothing more to tell the HAT
                log.warning("closing motor %d: %s", wheel, error)
            Device._used[motor.port] = False  # so the library's __del__ writes nothing more
        self._motors.clear()
        try:
            hat.shutdown()  # LIBRARY: coasts then zeroes every port, deselects, joins its threads
        except Exception as error:
            log.warning("closing the Build HAT: %s", error)
        _forget_hat()

    # -- counts ----------------------------------------------------------------------------------
    def _on_report(self, wheel: int, data: list[int]) -> None:
        """LIBRARY `BuildHAT.callbackloop` calls this with [speed, pos, apos] for each line; a
        wheel past its limit is braked here, on the line that shows it."""
        count = _wrap(self.signs[wheel] * int(data[1]))
        with self._lock:
            now = time.monotonic()
            self._positions[wheel] = count
            self._arrived[wheel] = now
            self._paired[wheel] = False
            self.reports += 1
            self._lines[wheel] += 1
            other = 1 - wheel
            if not self._paired[other] and now - self._arrived[other] < PAIR_S:
                left, right = self._positions
                assert left is not None and right is not None
                index = max(self._lines)  # a line lost on one motor does not shift the count
                self._phases.append(now - index * REPORT_S)
                at = min(self._phases) + index * REPORT_S
                self._lags.append(now - at)
                if len(self._lags) == self._lags.maxlen and min(self._lags) > 0.7 * REPORT_S:
                    # every recent pair late by most of a report: the count lost lines (or the
                    # stream stopped and went on), the grid moved: find it again from here
                    self._phases.clear()
                    self._lags.clear()
                    self._phases.append(now - index * REPORT_S)
                    at = now
                self._pairs.append((at, left, right))
                self._paired = [True, True]
            previous = self._positions_before[wheel]
            self._positions_before[wheel] = (count, now)
            consecutive = previous is not None and now - previous[1] < 1.5 * REPORT_S
            self._speed[wheel] = _wrap(count - previous[0]) / REPORT_S if consecutive and previous else None
            self._check_limit(wheel, count)

    def _check_limit(self, wheel: int, count: int) -> None:
        """Brake a wheel at its limit: now if this line shows it there, or timed between lines
        when the next line would come too late: from the wheel's speed, at the instant it reaches
        the limit less the brake's dead time (the line's way here and the brake's way back). Locked."""
        limit = self._limits[wheel]
        if limit is None or self._braked[wheel]:
            return
        remaining = limit - abs(_wrap(count - self._since[wheel]))
        speed = abs(self._speed[wheel] or 0.0)
        if remaining <= 0 or remaining <= speed * DEAD_S:
            self._brake_at_limit(wheel)
        elif remaining < speed * (REPORT_S + DEAD_S):
            delay = remaining / speed - DEAD_S
            timer = threading.Timer(delay, self._timed_brake, (wheel, self._generation[wheel]))
            timer.daemon = True
            self._braked[wheel] = True  # decided: no second timer, no renewal restarts it
            self._at_limit[wheel] = True
            timer.start()

    def _timed_brake(self, wheel: int, generation: int) -> None:
        with self._lock:
            if generation == self._generation[wheel] and self._at_limit[wheel]:
                self._brake_at_limit(wheel)

    def _brake_at_limit(self, wheel: int) -> None:
        self._braked[wheel] = self._at_limit[wheel] = True
        self.braked_on[wheel] = self._positions[wheel]
        command = f"port {self.ports[wheel]} ; pwm ; set 0"
        self._write_locked(command)
        self._sent[wheel] = command

    def read(self) -> Reading:
        """Both motors' counts of the newest report, timed on the HAT's own clock; never waits.

        The HAT reports on its own 10 ms grid, but a line's arrival here is late by the wire and
        by however long the library's threads waited for the interpreter (on a busy host, lines
        come in bunches). So a pair's time is its place on the grid: its report's index × 10 ms
        from the grid's phase, the least (arrival − index × 10 ms) of the recent pairs, the least
        delayed. Samples are then a whole number of reports apart (20 ms ± one report at a 20 ms
        time base), where the HAT measured them, not where the host happened to wake. It never
        blocks the bridge's worker (a command waits behind a read); `DeviceError` when the stream
        has been silent for STREAM_TIMEOUT_REPORTS. No serial round trip."""
        with self._lock:
            now = time.monotonic()
            if not self._pairs or now - self._pairs[-1][0] > STREAM_TIMEOUT_REPORTS * REPORT_S:
                silent = f"for {now - self._pairs[-1][0]:.2f} s" if self._pairs else "yet"
                raise DeviceError(
                    f"no position lines from the Build HAT {silent}: is it powered and on the header?"
                )
            at, left, right = self._pairs[-1]
        return Reading(left, right, at, time.time() * 1000.0 - (now - at) * 1000.0)

    def latest(self) -> Reading:
        """The newest pair now, without the clock's cadence (a check, a test); `DeviceError`
        when the stream is silent."""
        with self._lock:
            now = time.monotonic()
            if not self._pairs or now - self._pairs[-1][0] > STREAM_TIMEOUT_REPORTS * REPORT_S:
                raise DeviceError("no position lines from the Build HAT: is it powered and on the header?")
            at, left, right = self._pairs[-1]
        return Reading(left, right, at, time.time() * 1000.0 - (now - at) * 1000.0)

    # -- power -----------------------------------------------------------------------------------
    def apply(self, left: MotorOutput, right: MotorOutput, limit: WheelPair, since: Reading) -> None:
        """Both motors for the next time base, in one serial write; a driven wheel is braked once
        it has counted `limit` ticks past its count in `since` (on the position line that shows
        it), and by the HAT itself when no command renews its pulse within `pulse_s`."""
        power_max = self.profile.power_max
        parts: list[str] = []
        with self._lock:
            for wheel, (out, ticks, base) in enumerate(
                zip((left, right), (limit.left, limit.right), (since.left, since.right), strict=True)
            ):
                if (
                    out.mode in ("forward", "backward")
                    and not self.profile.power_min <= out.power <= power_max
                ):
                    raise InvalidInput(
                        f"motors[{wheel}].power",
                        f"must be a power level from {self.profile.power_min} to {power_max}",
                    )
                port = self.ports[wheel]
                current = self._positions[wheel]
                driven = out.mode in ("forward", "backward")
                if current is not None and self._limits[wheel] is not None:
                    old = self._limits[wheel] - abs(_wrap(current - self._since[wheel]))  # type: ignore[operator]
                    same_target = driven and abs((ticks - abs(_wrap(current - base))) - old) <= 1
                else:
                    same_target = False
                if not same_target:
                    self._generation[wheel] += 1
                    self._at_limit[wheel] = False
                if driven and (
                    ticks <= 0
                    or self._at_limit[wheel]
                    or (current is not None and abs(_wrap(current - base)) >= ticks)
                ):
                    out = MotorOutput("stop")  # at (or past, or timed to) its limit: brake, do not start
                self._limits[wheel], self._since[wheel] = ticks, base
                if self._at_limit[wheel]:
                    continue  # braked, or about to be, by its limit: leave it so
                self._braked[wheel] = out.mode in ("stop", "float")
                if out.mode == "float":  # PROTOCOL `coast`
                    command = f"port {port} ; coast"
                elif out.mode == "stop":  # PROTOCOL `pwm ; set 0`
                    command = f"port {port} ; pwm ; set 0"
                else:  # PROTOCOL `set pulse`: the HAT brakes by itself after pulse_s
                    duty = (1 if out.mode == "forward" else -1) * self.signs[wheel] * out.power / power_max
                    if self.pulse_s > 0:
                        command = f"port {port} ; pwm ; set pulse {duty:.3f} 0 {self.pulse_s:.3f} 0"
                        self._expect_pulse_done(port)
                    else:  # no HAT-side stop (to measure what it is worth): the duty holds until changed
                        command = f"port {port} ; pwm ; set {duty:.3f}"
                if command != self._sent[wheel] or "pulse" in command:
                    parts.append(command)
                    self._sent[wheel] = command
            if parts:
                self._write_locked(" ; ".join(parts))

    def brake(self) -> None:
        """Both motors braked now, whatever came before (the bridge's watchdog: never a float)."""
        with self._lock:
            self._limits = [None, None]
            self._braked = [True, True]
            self._at_limit = [False, False]
            self._generation = [g + 1 for g in self._generation]
            self._sent = [f"port {port} ; pwm ; set 0" for port in self.ports]
            self._write_locked(" ; ".join(self._sent))

    def _expect_pulse_done(self, port: int) -> None:
        """LIBRARY `BuildHAT.loop` pops a future for every `P<n>: pulse done` and dies of an
        IndexError on none: keep two ready (a pulse that ends, and one the firmware may report
        when a newer setpoint replaces it)."""
        from buildhat.devices import Device

        pending = Device._instance.pulseftr[port]
        while len(pending) < 2:
            pending.append(concurrent.futures.Future())

    def _write(self, command: str) -> None:
        with self._lock:
            self._write_locked(command)

    def _write_locked(self, command: str) -> None:
        """One line to the HAT through the library's serial port (LIBRARY `BuildHAT.write`)."""
        from buildhat.devices import Device

        try:
            Device._instance.write(f"{command}\r".encode())
        except Exception as error:  # serial.SerialException: the port is gone
            raise DeviceError(f"writing to the Build HAT on {self.device}: {error}") from error


def _check_ports(ports: Ports) -> tuple[int, int]:
    """The profile's motor ports as HAT ports; each sensor must be its motor's own encoder."""
    left = hat_port(ports.motor_left, "ports.motor_left")
    right = hat_port(ports.motor_right, "ports.motor_right")
    for side, sensor, motor in (
        ("left", ports.sensor_left, ports.motor_left),
        ("right", ports.sensor_right, ports.motor_right),
    ):
        if sensor != motor:
            raise InvalidInput(
                f"ports.sensor_{side}",
                f"a Build HAT motor counts with its own encoder: must be its motor's port {motor!r}",
            )
    if left == right:
        raise InvalidInput("ports.motor_right", "must differ from ports.motor_left")
    return left, right


class _Reports:
    """One motor's position lines, handed to the device (LIBRARY `Device.callback` keeps only a
    `WeakMethod`, so it must be a bound method that the device holds)."""

    def __init__(self, device: BuildHatDevice, wheel: int) -> None:
        self.device = device
        self.wheel = wheel

    def on_report(self, data: list[int]) -> None:
        self.device._on_report(self.wheel, data)


def _wrap(count: int) -> int:
    """The HAT's POS is a signed 32-bit counter; a mirrored motor's negated count wraps the same,
    and so does a difference of two counts across the wrap."""
    return (count + 2**31) % 2**32 - 2**31


def _forget_hat() -> None:
    """Let a later `Hat()` in this process start afresh: the library keeps its one HAT and which
    ports are used in class attributes and never clears them (LIBRARY `devices.Device`)."""
    from buildhat.devices import Device

    hat = Device._instance
    if hat is not None:
        ser = getattr(hat, "ser", None)
        if ser is not None:
            ser.close()
    Device._instance = None
    for port in Device._used:
        Device._used[port] = False
