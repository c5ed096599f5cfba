"""The fake brick answers as the NXT firmware does (firmware.py cites the source of each rule),
asked through nxt-python's own Brick over the socket and devfile backends."""

from __future__ import annotations

import socket
import struct
import time
from collections.abc import Iterator

import nxt.brick
import nxt.error
import nxt.locator
import nxt.motor
import pytest

from lejon_bus.profile import load_profile
from services.hardware.nxt.fake_brick import LATENCIES, FakeBrick, Latency
from services.hardware.nxt.firmware import OUTPUT_MODULE_ID, OUTPUT_SIZE, Firmware, Telegrams

B = nxt.motor.Port.B
ON_BRAKE = nxt.motor.Mode.ON | nxt.motor.Mode.BRAKE
RUNNING, IDLE = nxt.motor.RunState.RUNNING, nxt.motor.RunState.IDLE
UNREGULATED = nxt.motor.RegulationMode.IDLE


@pytest.fixture(params=["socket", "devfile"])
def brick(request: pytest.FixtureRequest) -> Iterator[tuple[FakeBrick, nxt.brick.Brick]]:
    with FakeBrick(load_profile("nxt"), LATENCIES["none"], noise=False) as fake:
        if request.param == "socket":
            host, port = fake.serve_socket()
            found = nxt.locator.find(backends=["socket"], server_host=host, server_port=port, config=None)
        else:
            found = nxt.locator.find(backends=["devfile"], filename=fake.serve_pty(), config=None)
        yield fake, found
        found.close()


def state(brick: nxt.brick.Brick) -> tuple[int, ...]:
    """(run state, tacho limit, tacho count, block count, rotation count) of port B."""
    out = brick.get_output_state(B)
    return (out[5].value, out[6], out[7], out[8], out[9])


def settle(fake: FakeBrick, seconds: float = 0.3) -> None:
    time.sleep(seconds)


def test_identity_firmware_battery_and_keep_alive(brick: tuple[FakeBrick, nxt.brick.Brick]) -> None:
    _, b = brick
    assert b.get_device_info()[:2] == ("NXT", "00:16:53:1A:2B:3C")
    assert b.get_firmware_version() == ((1, 124), (1, 29))
    assert b.get_battery_level() == 7900
    assert b.keep_alive() == 10 * 60 * 1000


def test_a_limit_stops_the_motor_by_itself_and_it_runs_on_while_its_power_runs_down(
    brick: tuple[FakeBrick, nxt.brick.Brick],
) -> None:
    fake, b = brick
    b.set_output_state(B, 100, ON_BRAKE, UNREGULATED, 0, RUNNING, 90)
    settle(fake, 0.6)
    run, limit, tacho, block, rotation = state(b)
    assert run == IDLE.value and limit == 90
    assert 100 < tacho < 200  # past 90: up to 100 ms more of a running-down power
    assert tacho == block == rotation
    assert state(b) == (run, limit, tacho, block, rotation)  # at rest


def test_set_output_state_keeps_the_tacho_count_and_adds_its_limit_to_the_target(
    brick: tuple[FakeBrick, nxt.brick.Brick],
) -> None:
    fake, b = brick
    b.set_output_state(B, 60, ON_BRAKE, UNREGULATED, 0, RUNNING, 0)  # run forever: the target follows
    settle(fake, 0.4)
    before = state(b)[2]
    b.set_output_state(B, 60, ON_BRAKE, UNREGULATED, 0, RUNNING, 50)
    assert state(b)[2] >= before  # not reset
    settle(fake, 0.6)
    run, _, tacho, _, rotation = state(b)
    assert run == IDLE.value and tacho >= before + 50 and rotation == tacho
    b.set_output_state(B, 60, ON_BRAKE, UNREGULATED, 0, RUNNING, 40)  # counts on from the last target
    settle(fake, 0.6)
    assert state(b)[0] == IDLE.value


def test_reset_motor_position_resets_the_rotation_or_the_block_count(
    brick: tuple[FakeBrick, nxt.brick.Brick],
) -> None:
    fake, b = brick
    b.set_output_state(B, 80, ON_BRAKE, UNREGULATED, 0, RUNNING, 60)
    settle(fake, 0.5)
    _, _, tacho, _, _ = state(b)
    b.reset_motor_position(B, True)
    assert state(b)[3] == 0 and state(b)[4] == tacho
    b.reset_motor_position(B, False)
    assert state(b)[4] == 0 and state(b)[2] == tacho


def test_brake_stops_shorter_than_float(brick: tuple[FakeBrick, nxt.brick.Brick]) -> None:
    fake, b = brick
    coasted = {}
    for name, mode, run in (("brake", ON_BRAKE, RUNNING), ("float", nxt.motor.Mode.IDLE, IDLE)):
        b.set_output_state(B, 100, ON_BRAKE, UNREGULATED, 0, RUNNING, 0)
        settle(fake, 0.4)
        at = state(b)[4]
        b.set_output_state(B, 0, mode, UNREGULATED, 0, run, 0)
        settle(fake, 0.5)
        coasted[name] = state(b)[4] - at
    assert coasted["float"] > 3 * coasted["brake"] > 0, coasted


def test_both_counts_in_one_iomapread_match_get_output_state(
    brick: tuple[FakeBrick, nxt.brick.Brick],
) -> None:
    fake, b = brick
    b.set_output_state(B, 50, ON_BRAKE, UNREGULATED, 0, RUNNING, 30)
    settle(fake, 0.5)
    module, data = b.read_io_map(OUTPUT_MODULE_ID, 1 * OUTPUT_SIZE, 2 * OUTPUT_SIZE)
    assert module == OUTPUT_MODULE_ID and len(data) == 64
    tacho, block, rotation, limit = struct.unpack_from("<iiiI", data, 0)
    assert (tacho, block, rotation, limit) == tuple(state(b)[i] for i in (2, 3, 4, 1))
    assert struct.unpack_from("<iiiI", data, OUTPUT_SIZE)[2] == 0  # C: nothing drove it
    with pytest.raises(nxt.error.ModuleNotFoundError):
        b.read_io_map(0x00010001, 0, 4)


def test_bad_ports_and_unknown_opcodes_are_answered_with_the_firmwares_codes() -> None:
    firmware = Firmware(load_profile("nxt"), noise=False)
    assert firmware.handle(bytes((0x00, 0x06, 3))) == bytes((0x02, 0x06, 0xC0)) + bytes(22)
    assert firmware.handle(bytes((0x00, 0x0A, 7, 0)))[2] == 0xC0  # type: ignore[index]
    assert firmware.handle(bytes((0x00, 0x42))) == bytes((0x02, 0x42, 0xBE))
    assert firmware.handle(bytes((0x80, 0x04, 1, 50, 1, 0, 0, 0x20, 0, 0, 0, 0))) is None  # no reply asked


def test_telegrams_that_arrive_together_are_split_and_each_answered() -> None:
    split = Telegrams()
    keep_alive, battery = bytes((0x00, 0x0D)), bytes((0x00, 0x0B))
    assert split.feed(keep_alive + battery[:1]) == [keep_alive]
    assert split.feed(battery[1:]) == [battery]
    with FakeBrick(load_profile("nxt"), Latency()) as fake:
        host, port = fake.serve_socket()
        with socket.create_connection((host, port), timeout=2.0) as s:
            s.sendall(bytes((0x98,)) + keep_alive + battery)  # the handshake and two telegrams at once
            got = b""
            while len(got) < 3 + 7 + 5:
                got += s.recv(1024)
    assert got[:3] == b"usb"
    assert got[3:6] == bytes((0x02, 0x0D, 0x00)) and got[10:13] == bytes((0x02, 0x0B, 0x00))


def test_latency_delays_each_reply_and_a_cut_link_answers_nothing() -> None:
    with FakeBrick(load_profile("nxt"), Latency((40.0, 40.0))) as fake:
        host, port = fake.serve_socket()
        b = nxt.locator.find(backends=["socket"], server_host=host, server_port=port, config=None)
        t = time.perf_counter()
        b.keep_alive()
        assert time.perf_counter() - t >= 0.039
        fake.cut()
        b._sock._sock.settimeout(0.5)
        with pytest.raises((OSError, struct.error)):  # closed (an empty reply) or silent (a timeout)
            b.keep_alive()
