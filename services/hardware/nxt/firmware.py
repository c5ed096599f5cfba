"""The fake NXT brick's firmware: the direct and system commands a bridge and nxt-python's locator
send, answered as the NXT firmware answers them, over a simulated robot's motors.

Pure and clock-free: `advance(ms)` moves the robot on (the link calls it with the wall clock),
`handle(telegram)` answers one telegram. References, beside each rule:

- [cmd] c_cmd.c `cCmdHandleRemoteCommands` of the NXT firmware (LEGO v1.29, github
  dlech/nxt-firmware, AT91SAM7S256/Source/c_cmd.c): the direct commands.
- [comm] c_comm.c `cCommInterprete`: the system commands (VERSIONS, DEVICEINFO, IOMAPREAD).
- [out] c_output.c `cOutputCtrl` (flags → d_output calls) and d_output.c (`dOutputCtrl`, every 1 ms:
  `dOutputSetSpeed`, `dOutputSetTachoLimit`, `dOutputTachoLimitControl`, `dOutputMotorIdleControl`,
  `dOutputResetTachoLimit`); c_output.iom: the OUTPUT struct (the IO map IOMAPREAD reads).
- [doc] LEGO MINDSTORMS NXT Bluetooth Developer Kit, appendix 2 "Direct commands" (telegram
  layout, reply bytes) and appendix 1 "Communication protocol" (system commands).

What the firmware does that a bridge must know (and the fake therefore does):
- SETOUTPUTSTATE sets speed, mode, regulation, turn, run state and the tacho limit; it does NOT
  reset the tacho count [cmd: RC_SET_OUT_STATE sets UPDATE_MODE | UPDATE_SPEED |
  UPDATE_TACHO_LIMIT only]. A limit adds to the motor's target count, in the direction of the new
  speed [out: dOutputSetTachoLimit, `MotorTachoCountToRun += / -=`]; limit 0 runs forever, and
  while it runs forever the target follows the count [out: dOutputTachoLimitControl, the
  `MotorRunForever` branch]. So a limit counts from the command only after the count was reset
  (RESET_COUNT, 0x21) or while the motor ran forever; else it counts from the previous target.
- The tacho count is reset by UPDATE_RESET_COUNT (direct command 0x21) [cmd: RC_UPDATE_RESET_COUNT;
  out: dOutputResetTachoLimit: count 0, target 0, run-forever off]; the rotation count only by
  RESETMOTORPOSITION(relative=False), the block count by RESETMOTORPOSITION(relative=True)
  [cmd: RC_RESET_POSITION]. All three count every encoder step [out: dOutputCtrl adds the same
  capture to CurrentCaptureCount, MotorBlockTachoCount, RotationCaptureCount].
- At the limit the run state goes IDLE [out: dOutputTachoLimitControl, dOutputMotorReachedTachoLimit]
  and an idle motor runs on in coast mode while its power runs down by one level per ms [out:
  dOutputMotorIdleControl: INSERTMode(COAST_MOTOR_MODE), MotorActualSpeed−−]: from full power it
  is still driven for 100 ms. So is a floated output (no MOTORON: dOutputSetSpeed(IDLE)).
  The fake drives the motor at the decaying power (coast-mode PWM taken as driving), then floats it.
- Brake: MOTORON | BRAKE at power 0 in RUNNING sets the power to 0 at once (unregulated:
  MotorActualSpeed = MotorTargetSpeed) and shorts the motor [out: cOutputCtrl UPDATE_MODE →
  dOutputSetMode(BRAKE)]; without BRAKE the output's off-phase coasts.
- Speed regulation (REGULATED, regmode SPEED) and ramps (RAMPUP/RAMPDOWN) are not modelled: the
  power drives the motor as given, RAMPUP/RAMPDOWN as RUNNING (the bridge never asks for them).
- A port ≥ 3 (and not 0xFF, "all") is refused with 0xC0 [cmd]; an unknown opcode with 0xBE
  [cmd: default branch]; IOMAPREAD of another module with 0x90 (module not found).
- KEEPALIVE answers the sleep timeout in ms (minutes × 60000) [cmd: RC_KEEP_ALIVE].
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

import msgspec
import numpy as np

from lejon_bus.errors import InvalidInput
from schemas.common import Pose
from schemas.profile import DriveParameters
from services.codes import BACKWARD, FLOAT, FORWARD, STOP
from services.rcx_sim.physics import RcxSimBatch

PORTS = ("A", "B", "C")

DIRECT, SYSTEM, REPLY = 0x00, 0x01, 0x02
NO_REPLY = 0x80
SET_OUT_STATE, GET_OUT_STATE, RESET_POSITION = 0x04, 0x06, 0x0A
GET_BATT_LVL, KEEP_ALIVE, UPDATE_RESET_COUNT = 0x0B, 0x0D, 0x21
VERSIONS, IOMAPREAD, DEVICEINFO = 0x88, 0x94, 0x9B

MOTORON, BRAKE, REGULATED = 0x01, 0x02, 0x04
"""Output modes [c_output.iom]."""
RUN_IDLE, RUN_RAMPUP, RUN_RUNNING, RUN_RAMPDOWN = 0x00, 0x10, 0x20, 0x40

OUTPUT_MODULE_ID = 0x00020001
"""The output module's id [c_output.c `cOutput` header: 0x00020001L]."""
OUTPUT_SIZE = 32
"""sizeof(OUTPUT) [c_output.iom]: TachoCnt, BlockTachoCount, RotationCount (SLONG), TachoLimit
(ULONG), MotorRPM (SWORD), then 14 bytes: Flags, Mode, Speed, ActualSpeed, P, I, D, RunState,
RegMode, Overloaded, SyncTurnParameter, Options, MaxSpeed, MaxAcceleration."""
IOMAP_SIZE = 3 * OUTPUT_SIZE + 2
"""IOMAPOUTPUT: three OUTPUTs, RegulationTime, RegulationOptions."""
ROTATION_OFFSET = 8
"""RotationCount within an OUTPUT: both wheels' counts in one IOMAPREAD."""

ILLEGAL_VALUE, UNKNOWN_COMMAND, MODULE_NOT_FOUND, OUT_OF_BOUNDS = 0xC0, 0xBE, 0x90, 0x91

FIRMWARE = (1, 29)
PROTOCOL = (1, 124)
"""[c_loader.iom] PROTOCOLVERSION 0x017C (1.124); LEGO's v1.29 firmware."""
SLEEP_MINUTES = 10

TELEGRAM_LENGTHS = {
    SET_OUT_STATE: 12,
    GET_OUT_STATE: 3,
    RESET_POSITION: 4,
    GET_BATT_LVL: 2,
    KEEP_ALIVE: 2,
    UPDATE_RESET_COUNT: 3,
    VERSIONS: 2,
    IOMAPREAD: 10,
    DEVICEINFO: 2,
}
"""Bytes of each telegram the fake knows, type and opcode included [doc]: how telegrams that
arrive together on a raw stream (the socket backend has no length prefix) are split."""

SLICE_MS = 2
"""The robot advances in steps of this; the firmware checks limits every 1 ms [out: dOutputCtrl]."""


def _s32(value: int) -> int:
    """A count kept in a C SLONG: wraps as two's complement."""
    return (value + 2**31) % 2**32 - 2**31


@dataclass
class Output:
    """One output port's state [c_output.iom OUTPUT, d_output.c MOTORDATA]."""

    speed: int = 0
    mode: int = 0
    reg_mode: int = 0
    turn: int = 0
    run_state: int = RUN_IDLE
    tacho_limit: int = 0
    tacho_count: int = 0
    block_count: int = 0
    rotation_count: int = 0
    target: int = 0
    """MotorTachoCountToRun."""
    run_forever: bool = True
    set_speed: int = 0
    """MotorSetSpeed: the speed the limit's direction follows."""
    actual: float = 0.0
    """MotorActualSpeed: the power the motor gets (runs down by 1 per ms when idle)."""

    def pack(self) -> bytes:
        """The OUTPUT struct as the IO map holds it (little endian, 32 bytes)."""
        return struct.pack(
            "<iiiIhBBbbBBBBBBbBbb",
            _s32(self.tacho_count),
            _s32(self.block_count),
            _s32(self.rotation_count),
            self.tacho_limit,
            0,
            0,
            self.mode,
            self.speed,
            round(self.actual),
            96,
            32,
            32,
            self.run_state,
            self.reg_mode,
            0,
            self.turn,
            0,
            80,
            20,
        )


@dataclass
class Wiring:
    """Which output port drives which wheel of the simulated robot (the third has no motor)."""

    left: str = "B"
    right: str = "C"

    def wheel(self, port: int) -> int | None:
        name = PORTS[port]
        return 0 if name == self.left else 1 if name == self.right else None


@dataclass
class BrickIdentity:
    name: str = "NXT"
    address: bytes = bytes.fromhex("001653" + "1a2b3c")
    battery_mv: int = 7900


class Firmware:
    """The brick: three outputs, two of them on a simulated robot's wheels."""

    def __init__(
        self,
        robot: DriveParameters,
        wiring: Wiring | None = None,
        seed: int = 0,
        noise: bool = True,
        identity: BrickIdentity | None = None,
        rotation_start: int = 0,
    ) -> None:
        """`robot`: the robot behind the brick (its [sim] physics); an NXT motor's encoder turns
        with the motor, so its counts run backward exactly when the motor is reversed.
        `rotation_start`: every count starts here (near 2**31 − 1 to watch the counter wrap)."""
        self.wiring = wiring or Wiring()
        for side, port in (("left", self.wiring.left), ("right", self.wiring.right)):
            if port not in PORTS:
                raise InvalidInput(
                    f"wiring.{side}", f"must be an output port {', '.join(PORTS)}, got {port!r}"
                )
        self.identity = identity or BrickIdentity()
        physics = msgspec.structs.replace(
            robot,
            time_base_ms=SLICE_MS,
            sensors_count_backward=robot.motors_reversed,
            sim=msgspec.structs.replace(robot.sim, internal_step_ms=float(SLICE_MS), command_latency_ms=0.0),
        )
        self.robot = RcxSimBatch(physics, [seed], noise)
        self.outputs = [Output() for _ in PORTS]
        for out in self.outputs:
            out.tacho_count = out.block_count = out.rotation_count = rotation_start
        self.time_ms = 0.0
        self._raw = self.robot.raw()[0].copy()

    # -- the motors, every slice [out: dOutputCtrl] ---------------------------------------------

    def advance(self, until_ms: float) -> None:
        """Run the robot on to `until_ms` (brick time), slice by slice, checking the limits."""
        while self.time_ms + SLICE_MS <= until_ms:
            mode = np.zeros((1, 2), dtype=np.int64)
            power = np.zeros((1, 2), dtype=np.int64)
            for port, out in enumerate(self.outputs):
                wheel = self.wiring.wheel(port)
                self._run_down(out)
                if wheel is not None:
                    mode[0, wheel], power[0, wheel] = self._drive(out)
            raw = self.robot.step(mode, power)[0]
            self.time_ms += SLICE_MS
            for port, out in enumerate(self.outputs):
                wheel = self.wiring.wheel(port)
                step = 0 if wheel is None else int(raw[wheel] - self._raw[wheel])
                out.tacho_count = _s32(out.tacho_count + step)
                out.block_count = _s32(out.block_count + step)
                out.rotation_count = _s32(out.rotation_count + step)
                self._limit(out)
            self._raw = raw.copy()

    @staticmethod
    def _run_down(out: Output) -> None:
        """The power the motor gets this slice [out: dOutputCtrl → RUNNING: the set speed at once;
        IDLE: dOutputMotorIdleControl, one level per ms towards 0]."""
        if out.run_state != RUN_IDLE:
            out.actual = float(out.speed)
        elif out.actual > 0:
            out.actual = max(0.0, out.actual - SLICE_MS)
        elif out.actual < 0:
            out.actual = min(0.0, out.actual + SLICE_MS)

    @staticmethod
    def _drive(out: Output) -> tuple[int, int]:
        """What the output does to its motor this slice: physics mode and power level."""
        if out.actual != 0:
            return (FORWARD if out.actual > 0 else BACKWARD), min(round(abs(out.actual)), 100)
        if out.run_state != RUN_IDLE and out.mode & MOTORON and out.mode & BRAKE:
            return STOP, 0
        return FLOAT, 0

    @staticmethod
    def _limit(out: Output) -> None:
        """[out: dOutputTachoLimitControl] in RUNNING (ramps taken as running)."""
        if out.run_state == RUN_IDLE:
            return
        if out.run_forever:
            if out.speed != 0:
                out.target = out.tacho_count
            return
        if (out.set_speed > 0 and out.tacho_count >= out.target) or (
            out.set_speed < 0 and out.tacho_count <= out.target
        ):
            out.run_state = RUN_IDLE

    # -- telegrams -------------------------------------------------------------------------------

    def handle(self, telegram: bytes) -> bytes | None:
        """The reply to one telegram (type, opcode, payload), None when none is asked for."""
        if len(telegram) < 2:
            return None
        kind, opcode, body = telegram[0], telegram[1], telegram[2:]
        wants_reply = not kind & NO_REPLY
        status, payload = self._execute(kind & 0x7F, opcode, body)
        if not wants_reply:
            return None
        return bytes((REPLY, opcode, status)) + payload

    def _execute(self, kind: int, opcode: int, body: bytes) -> tuple[int, bytes]:
        expected = TELEGRAM_LENGTHS.get(opcode)
        if expected is None or kind not in (DIRECT, SYSTEM) or len(body) != expected - 2:
            return UNKNOWN_COMMAND, b""
        if opcode == SET_OUT_STATE:
            return self._set_output_state(body), b""
        if opcode == GET_OUT_STATE:
            return self._get_output_state(body[0])
        if opcode == RESET_POSITION:
            return self._reset_position(body[0], bool(body[1])), b""
        if opcode == UPDATE_RESET_COUNT:
            return self._reset_count(body[0]), b""
        if opcode == KEEP_ALIVE:  # [cmd: RC_KEEP_ALIVE] the sleep timeout in ms
            return 0, struct.pack("<I", SLEEP_MINUTES * 60 * 1000)
        if opcode == GET_BATT_LVL:  # [cmd: RC_GET_BATT_LVL] mV
            return 0, struct.pack("<H", self.identity.battery_mv)
        if opcode == VERSIONS:  # [comm: VERSIONS] protocol minor, major, firmware minor, major
            return 0, bytes((PROTOCOL[1], PROTOCOL[0], FIRMWARE[1], FIRMWARE[0]))
        if opcode == DEVICEINFO:  # [comm: DEVICEINFO] name[15], address[7], link quality[4], flash
            name = self.identity.name.encode("ascii")[:14].ljust(15, b"\0")
            return 0, name + self.identity.address.ljust(7, b"\0") + bytes(4) + struct.pack("<I", 0)
        return self._iomap_read(body)

    def _ports(self, port: int) -> list[Output] | None:
        if port == 0xFF:  # "all ports" [cmd: RC_SET_OUT_STATE]
            return self.outputs
        return [self.outputs[port]] if port < len(self.outputs) else None

    def _set_output_state(self, body: bytes) -> int:
        port, power, mode, reg_mode, turn, run_state, limit = struct.unpack("<BbBBbBI", body)
        outputs = self._ports(port)
        if outputs is None:
            return ILLEGAL_VALUE
        for out in outputs:
            out.speed, out.mode, out.reg_mode, out.turn, out.tacho_limit = power, mode, reg_mode, turn, limit
            # UPDATE_SPEED [out: cOutputCtrl → dOutputSetSpeed], only with MOTORON
            if mode & MOTORON:
                out.run_state = run_state
                out.set_speed = power
            # UPDATE_MODE: without MOTORON the output is off [out: dOutputSetSpeed(0, 0, 0)]
            else:
                out.run_state = RUN_IDLE
                out.speed = out.set_speed = 0
            # UPDATE_TACHO_LIMIT [out: dOutputSetTachoLimit]
            if limit == 0:
                out.run_forever = True
            else:
                out.run_forever = False
                out.target += limit if out.set_speed > 0 else -limit
        return 0

    def _get_output_state(self, port: int) -> tuple[int, bytes]:
        if port >= len(self.outputs):
            return ILLEGAL_VALUE, bytes(22)  # [cmd: RC_GET_OUT_STATE] error and all zeros
        out = self.outputs[port]
        return 0, struct.pack(
            "<BbBBbBIiii",
            port,
            out.speed,
            out.mode,
            out.reg_mode,
            out.turn,
            out.run_state,
            out.tacho_limit,
            out.tacho_count,
            out.block_count,
            out.rotation_count,
        )

    def _reset_position(self, port: int, relative: bool) -> int:
        if port >= len(self.outputs):
            return ILLEGAL_VALUE
        out = self.outputs[port]
        if relative:  # UPDATE_RESET_BLOCK_COUNT [out: dOutputResetBlockTachoLimit]
            out.block_count = 0
        else:  # UPDATE_RESET_ROTATION_COUNT [out: dOutputResetRotationCaptureCount]
            out.rotation_count = 0
        return 0

    def _reset_count(self, port: int) -> int:
        if port >= len(self.outputs):
            return ILLEGAL_VALUE
        out = self.outputs[port]  # [out: dOutputResetTachoLimit]
        out.tacho_count = 0
        out.target = 0
        out.run_forever = False
        return 0

    def _iomap_read(self, body: bytes) -> tuple[int, bytes]:
        module, offset, size = struct.unpack("<IHH", body)
        if module != OUTPUT_MODULE_ID:
            return MODULE_NOT_FOUND, struct.pack("<IH", module, 0)
        data = b"".join(out.pack() for out in self.outputs) + bytes((100, 0))
        if offset + size > len(data):
            return OUT_OF_BOUNDS, struct.pack("<IH", module, 0)
        return 0, struct.pack("<IH", module, size) + data[offset : offset + size]

    # -- the truth --------------------------------------------------------------------------------

    def true_pose(self) -> Pose:
        b = self.robot
        return Pose(float(b.x[0]), float(b.y[0]), float(np.degrees(b.theta[0])))


@dataclass
class Telegrams:
    """Splits a raw byte stream into telegrams by their known lengths (the socket backend sends
    them back to back with nothing between)."""

    buffer: bytearray = field(default_factory=bytearray)

    def feed(self, data: bytes) -> list[bytes]:
        self.buffer += data
        out: list[bytes] = []
        while len(self.buffer) >= 2:
            length = TELEGRAM_LENGTHS.get(self.buffer[1])
            if length is None:  # unknown: answered as one, the rest of what came is dropped
                out.append(bytes(self.buffer))
                self.buffer.clear()
                break
            if len(self.buffer) < length:
                break
            out.append(bytes(self.buffer[:length]))
            del self.buffer[:length]
        return out
