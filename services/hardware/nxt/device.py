"""An NXT brick as a `WheelDevice`, through nxt-python (its locator, backends, Brick, Telegram).

Per cycle one round trip: an IOMAPREAD of the output module's map over both wheels' OUTPUT
structs gives both rotation counts, both tacho counts, the tacho limits and run states at once
(two GETOUTPUTSTATEs would be two round trips). Writes are SETOUTPUTSTATEs without a reply,
unregulated (nxt-python's `Motor.run` asks for speed regulation), only where an output changes
or a driving wheel's limit moves on.

Odometry reads `rotation_count`: the firmware's tacho count is what a tacho limit counts on and is
reset for it here (UPDATE_RESET_COUNT, direct command 0x21). A limit adds to the motor's target
count (d_output.c `dOutputSetTachoLimit`, see `firmware.py`), so this bridge keeps that target per
wheel: a driving command's limit is the ticks from the target to the stop point, the stop point
being `limit` ticks past the wheel's tacho count in the sample the command answers. At a direction
or mode change the count is reset first (the target is 0 then). If a read shows a TachoLimit that
is not the last one sent (a write got lost) the wheel is reset again on its next command.
"""

from __future__ import annotations

import contextlib
import socket
import struct
import termios
import time
from dataclasses import dataclass
from typing import Any

import nxt.brick
import nxt.error
import nxt.locator
import nxt.motor
import nxt.telegram

from lejon_bus.errors import InvalidInput
from schemas.common import WheelPair
from schemas.profile import Ports
from schemas.rcx import MotorOutput
from services.hardware.contract import DeviceError, DeviceInfo, Reading
from services.hardware.nxt.firmware import OUTPUT_MODULE_ID, OUTPUT_SIZE, PORTS

COUNTER_MAX = 2**31 - 1
"""RotationCount is a SLONG [c_output.iom]."""
REPLY_TIMEOUT_S = 1.0
"""A reply later than this is taken as lost (nxt-python waits forever by itself)."""
_ON, _BRAKE = nxt.motor.Mode.ON, nxt.motor.Mode.BRAKE
_OUT = struct.Struct("<iiiI")
"""TachoCnt, BlockTachoCount, RotationCount, TachoLimit at the start of an OUTPUT."""
_RUN_STATE_OFFSET = 25


@dataclass(frozen=True)
class Transport:
    """Where the brick is: `usb`, `bluetooth:ADDR`, `socket:HOST:PORT`, `devfile:PATH`."""

    kind: str
    address: str = ""
    port: int = 0

    @classmethod
    def parse(cls, text: str) -> Transport:
        kind, _, rest = text.partition(":")
        if kind == "usb" and not rest:
            return cls("usb")
        if kind == "bluetooth" and rest:
            return cls("bluetooth", rest)
        if kind == "devfile" and rest:
            return cls("devfile", rest)
        if kind == "socket":
            host, _, port = rest.rpartition(":")
            if host and port.isdigit() and 0 < int(port) < 65536:
                return cls("socket", host, int(port))
        raise InvalidInput(
            "transport", "must be usb, bluetooth:ADDRESS, socket:HOST:PORT, devfile:PATH or fake"
        )

    def find(self) -> nxt.brick.Brick:
        """The brick through nxt-python's locator (no configuration file read)."""
        filters: dict[str, Any] = {}
        if self.kind == "bluetooth":
            filters = {"host": self.address}
        elif self.kind == "socket":
            filters = {"server_host": self.address, "server_port": self.port}
        elif self.kind == "devfile":
            filters = {"filename": self.address}
        try:
            return nxt.locator.find(backends=[self.kind], config=None, **filters)
        except nxt.locator.BrickNotFoundError:
            raise DeviceError(f"no NXT brick found over {self}: {_HINTS[self.kind]}") from None
        except (OSError, ImportError, nxt.error.ProtocolError) as error:
            raise DeviceError(f"cannot reach the NXT over {self}: {error}; {_HINTS[self.kind]}") from error

    def __str__(self) -> str:
        if self.kind == "socket":
            return f"socket {self.address}:{self.port}"
        return f"{self.kind} {self.address}".strip()


_HINTS = {
    "usb": "is it switched on and plugged in, and may this user open it (the udev rule in "
    "docs/guide/hardware.md)? pyusb needs libusb",
    "bluetooth": "is it paired and switched on, with Bluetooth on (the NXT's menu)? the bluetooth "
    "backend needs pybluez; or bind it with rfcomm and use devfile:/dev/rfcomm0",
    "socket": "is the server (nxt-server or lejon fake-device nxt) listening there?",
    "devfile": "does the device file exist (rfcomm bind, or the fake brick's pty)?",
}


@dataclass
class _Wheel:
    port: nxt.motor.Port
    sent: tuple[str, int] = ("", 0)
    """What the brick was last told: (mode, signed power)."""
    target: int = 0
    """The firmware's target count (MotorTachoCountToRun) as this bridge keeps it."""
    limit: int = 0
    """The TachoLimit last sent."""
    synced: bool = False
    """The target is known: the count was reset since the last mode or direction change."""
    generation: int = 0
    """Resets of the tacho count so far: a reading from before the last one counts from elsewhere."""
    rotation: int | None = None
    read_at: float = 0.0
    speed: float = 0.0
    """Ticks per second between the last two reads."""


class NxtDevice:
    """A `WheelDevice` on one NXT brick; blocking, to be called from one thread."""

    limit_brakes = False
    """At its tacho limit an NXT output goes idle and runs its power down by one level a ms
    (d_output.c `dOutputMotorIdleControl`): from full power ~50 ticks on. The bridge brakes on
    the tick; the tacho limit is the guard only."""

    def __init__(self, transport: Transport | str) -> None:
        self.transport = Transport.parse(transport) if isinstance(transport, str) else transport
        self.brick: nxt.brick.Brick | None = None
        self.wheels: tuple[_Wheel, _Wheel] | None = None
        self.writes = 0
        self.reads = 0
        self.round_trip_s = 0.0
        """The last read's round trip."""

    # -- open ------------------------------------------------------------------------------------

    def open(self, ports: Ports) -> DeviceInfo:
        left, right = _check_ports(ports)
        self.brick = self.transport.find()
        _arm_timeout(self.brick, REPLY_TIMEOUT_S)
        with self._link("identify"):
            name, address, _, _ = self.brick.get_device_info()
            _, (major, minor) = self.brick.get_firmware_version()
            battery = self.brick.get_battery_level()
            self.brick.keep_alive()
        self.wheels = (_Wheel(left), _Wheel(right))
        with self._link("float the motors"):
            for wheel in self.wheels:
                self._float(wheel)
        return DeviceInfo(
            "NXT",
            f"{name} ({address})",
            f"{major}.{minor:02d}",
            battery,
            PORTS,
            COUNTER_MAX,
            str(self.transport),
        )

    # -- read ------------------------------------------------------------------------------------

    def read(self) -> Reading:
        brick, wheels = self._open()
        first = min(w.port.value for w in wheels)
        last = max(w.port.value for w in wheels)
        with self._link("read the counts"):
            t0 = time.monotonic()
            wall = time.time()
            _, data = brick.read_io_map(
                OUTPUT_MODULE_ID, first * OUTPUT_SIZE, (last - first + 1) * OUTPUT_SIZE
            )
            t1 = time.monotonic()
        self.reads += 1
        if len(data) < (last - first + 1) * OUTPUT_SIZE:
            raise DeviceError(f"the brick answered {len(data)} bytes of its output map")
        fields = []
        for wheel in wheels:
            at = (wheel.port.value - first) * OUTPUT_SIZE
            tacho, _, rotation, limit = _OUT.unpack_from(data, at)
            fields.append((rotation, tacho, limit, data[at + _RUN_STATE_OFFSET]))
        (rl, tl, ll, sl), (rr, tr, lr, sr) = fields
        half = (t1 - t0) / 2.0
        self.round_trip_s = t1 - t0
        for wheel, rotation, limit in zip(wheels, (rl, rr), (ll, lr), strict=True):
            if wheel.sent[0] == "drive" and limit != wheel.limit:
                wheel.synced = False  # the brick never got the last limit: reset on the next command
            if wheel.rotation is not None and t0 + half > wheel.read_at:
                wheel.speed = (rotation - wheel.rotation) / (t0 + half - wheel.read_at)
            wheel.rotation, wheel.read_at = rotation, t0 + half
        marks = (tl, tr, wheels[0].generation, wheels[1].generation, ll, lr, sl, sr)
        return Reading(rl, rr, t0 + half, wall * 1000.0 + half * 1000.0, marks)

    # -- apply -----------------------------------------------------------------------------------

    def apply(self, left: MotorOutput, right: MotorOutput, limit: WheelPair, since: Reading) -> None:
        _, wheels = self._open()
        with self._link("set the outputs"):
            pairs = zip(wheels, (left, right), (limit.left, limit.right), strict=True)
            for i, (wheel, out, ticks) in enumerate(pairs):
                if out.mode == "float":
                    self._float(wheel)
                elif out.mode == "stop" or out.power == 0:
                    self._brake(wheel)
                else:
                    self._drive(wheel, out, ticks, since, i)

    def _drive(self, wheel: _Wheel, out: MotorOutput, ticks: int, since: Reading, i: int) -> None:
        """Drive until `ticks` past the wheel's count in `since`: move the target on where it
        only grows (exact: both in tacho counts of the same read), else reset the count and
        count the limit from now, less what the wheel has driven since the read (estimated from
        its speed and the link's latency)."""
        if ticks <= 0:
            self._brake(wheel)
            return
        sign = 1 if out.mode == "forward" else -1
        power = sign * min(out.power, 100)
        marks = since.marks
        known = len(marks) == 8 and marks[2 + i] == wheel.generation
        steady = wheel.sent[0] == "drive" and (wheel.sent[1] > 0) == (sign > 0)
        if known and wheel.synced and steady:
            ahead = sign * (marks[i] + sign * ticks - wheel.target)
            if ahead > 0:
                self._set(wheel, power, _ON | _BRAKE, nxt.motor.RunState.RUNNING, ahead)
                wheel.target += sign * ahead
                wheel.sent = ("drive", power)
                return
            if ahead == 0 and wheel.sent[1] == power:
                return
        driven = abs(wheel.speed) * max(0.0, time.monotonic() - since.read_at + self.round_trip_s / 2.0)
        rest = ticks - round(driven)
        if rest <= 0:
            self._brake(wheel)
            return
        self._reset_count(wheel)
        self._set(wheel, power, _ON | _BRAKE, nxt.motor.RunState.RUNNING, rest)
        wheel.target = sign * rest
        wheel.sent = ("drive", power)

    def _brake(self, wheel: _Wheel) -> None:
        """Power 0 with BRAKE on: the motor's terminals shorted (c_output.c UPDATE_MODE)."""
        if wheel.sent != ("stop", 0):
            self._set(wheel, 0, _ON | _BRAKE, nxt.motor.RunState.RUNNING, 0)
            wheel.sent, wheel.synced = ("stop", 0), False

    def _float(self, wheel: _Wheel) -> None:
        """Output off, no BRAKE: the motor coasts."""
        if wheel.sent != ("float", 0):
            self._set(wheel, 0, nxt.motor.Mode.IDLE, nxt.motor.RunState.IDLE, 0)
            wheel.sent, wheel.synced = ("float", 0), False

    def _set(
        self, wheel: _Wheel, power: int, mode: nxt.motor.Mode, run: nxt.motor.RunState, limit: int
    ) -> None:
        brick, _ = self._open()
        brick.set_output_state(wheel.port, power, mode, nxt.motor.RegulationMode.IDLE, 0, run, limit)
        wheel.limit = limit
        self.writes += 1

    def _reset_count(self, wheel: _Wheel) -> None:
        """UPDATE_RESET_COUNT (0x21), no reply: tacho count and target 0 (d_output.c
        `dOutputResetTachoLimit`); nxt-python names the opcode but has no method for it."""
        brick, _ = self._open()
        telegram = nxt.telegram.Telegram(nxt.telegram.Opcode.DIRECT_UPDATE_RESET_COUNT, reply_req=False)
        telegram.add_u8(wheel.port.value)
        brick._cmd_noreply(telegram)
        wheel.target, wheel.synced = 0, True
        wheel.generation += 1
        self.writes += 1

    # -- the rest --------------------------------------------------------------------------------

    def keep_alive(self) -> None:
        brick, _ = self._open()
        with self._link("keep the brick awake"):
            brick.keep_alive()

    def close(self) -> None:
        if self.brick is None:
            return
        with contextlib.suppress(Exception):
            if self.wheels is not None:
                for wheel in self.wheels:
                    wheel.sent = ("", 0)
                    self._float(wheel)
        with contextlib.suppress(Exception):
            self.brick.close()
        self.brick = None

    def _open(self) -> tuple[nxt.brick.Brick, tuple[_Wheel, _Wheel]]:
        if self.brick is None or self.wheels is None:
            raise DeviceError("the NXT is not open")
        return self.brick, self.wheels

    @contextlib.contextmanager
    def _link(self, doing: str) -> Any:
        """nxt-python's and the link's errors as one DeviceError saying what failed."""
        try:
            yield
        except (OSError, struct.error, nxt.error.ProtocolError, ValueError) as error:
            _drain(self.brick)
            detail = (
                "no answer"
                if isinstance(error, TimeoutError | struct.error)
                else str(error) or type(error).__name__
            )
            raise DeviceError(f"NXT over {self.transport}: could not {doing}: {detail}") from error


def _check_ports(ports: Ports) -> tuple[nxt.motor.Port, nxt.motor.Port]:
    """The profile's [ports] on an NXT: two different output ports, each wheel counted by its own
    motor's encoder (the NXT motor has it built in)."""
    names = {"motor_left": ports.motor_left, "motor_right": ports.motor_right}
    for field, port in names.items():
        if port not in PORTS:
            raise InvalidInput(
                f"ports.{field}", f"must be an NXT output port ({', '.join(PORTS)}), got {port!r}"
            )
    if ports.motor_left == ports.motor_right:
        raise InvalidInput("ports.motor_right", f"must differ from motor_left ({ports.motor_left})")
    for side in ("left", "right"):
        sensor, motor = getattr(ports, f"sensor_{side}"), getattr(ports, f"motor_{side}")
        if sensor != motor:
            raise InvalidInput(
                f"ports.sensor_{side}",
                f"must be motor_{side} ({motor}): an NXT counts a wheel on its motor's own encoder, "
                f"got {sensor!r}",
            )
    return nxt.motor.Port[ports.motor_left], nxt.motor.Port[ports.motor_right]


def _arm_timeout(brick: nxt.brick.Brick, seconds: float) -> None:
    """nxt-python's socket, Bluetooth and device-file backends wait for a reply forever: give them a
    timeout (the socket's, or the tty's VTIME: a read returns short after it, which nxt-python's
    unpack of the length prefix refuses)."""
    sock = getattr(brick, "_sock", None)
    inner = getattr(sock, "_sock", None)
    if isinstance(inner, socket.socket):
        inner.settimeout(seconds)
        if inner.family in (socket.AF_INET, socket.AF_INET6):  # no Nagle: a write then a read would
            inner.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # wait for a delayed ACK
    elif inner is not None and hasattr(inner, "settimeout"):  # pybluez
        inner.settimeout(seconds)
    device = getattr(sock, "_device", None)
    if device is not None:
        with contextlib.suppress(termios.error, OSError):
            attrs = termios.tcgetattr(device.fileno())
            attrs[6][termios.VMIN] = 0
            attrs[6][termios.VTIME] = max(1, min(255, round(seconds * 10)))
            termios.tcsetattr(device.fileno(), termios.TCSANOW, attrs)


def _drain(brick: nxt.brick.Brick | None) -> None:
    """After a lost reply, drop whatever arrives late so the next reply is the next request's."""
    sock = getattr(getattr(brick, "_sock", None), "_sock", None)
    if isinstance(sock, socket.socket):
        timeout = sock.gettimeout()
        try:
            sock.settimeout(0.05)
            while sock.recv(1024):
                pass
        except OSError:
            pass
        finally:
            with contextlib.suppress(OSError):
                sock.settimeout(timeout)
