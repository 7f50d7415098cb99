"""The Dynamixel emulator on a pty, spoken to by ROBOTIS's own SDK, with each wire fault it can inject.

The SDK is the oracle here: if the SDK accepts the emulator's replies (and
fails on the injected faults the way it fails on real ones), the driver sees a
faithful bus. The port is the driver's PortHandler subclass with a generous
reply budget: the SDK's own busy-polls and, in one process with the emulator,
starves it of the GIL, which on a loaded machine breaks the stock 34 ms.
"""

from __future__ import annotations

import termios

import pytest
from dynamixel_sdk import (COMM_RX_CORRUPT, COMM_RX_TIMEOUT, COMM_SUCCESS, GroupBulkRead,
                           GroupSyncRead, GroupSyncWrite, PacketHandler)
from serial import SerialException

from fetchd.clock import MonotonicClock
from fetchd.drivers.dynamixel.port import LockedPort
from fetchd.hil.dynamixel_emulator import HW_OVERLOAD, DynamixelEmulator, WireFaults
from fetchd.hil.dynamixel_plant import KinematicJointPlant

IDS = (1, 2, 3)
PRESENT_POSITION, GOAL_POSITION, TORQUE, MODE, HW_ERROR = 132, 116, 64, 11, 70
REPLY_TIMEOUT = 0.2


@pytest.fixture
def bus():
    clock = MonotonicClock()
    plant = KinematicJointPlant(clock, {1: 0.0, 2: 0.5, 3: -0.5})
    emu = DynamixelEmulator(IDS, plant, seed=1).start()
    port = LockedPort(emu.port, REPLY_TIMEOUT)
    port.open(1_000_000)
    try:
        yield emu, port, PacketHandler(2.0)
    finally:
        port.close()
        emu.close()


def ticks(rad: float) -> int:
    return 2048 + round(rad * 4096 / (2 * 3.141592653589793))


def test_a_servo_powers_up_holding_where_it_is(bus):
    emu, port, ph = bus
    assert ph.read4ByteTxRx(port, 3, GOAL_POSITION)[0] == ticks(-0.5)
    assert ph.read1ByteTxRx(port, 3, TORQUE)[0] == 0


def test_ping_and_read_present_position(bus):
    emu, port, ph = bus
    model, result, error = ph.ping(port, 1)
    assert (model, result, error) == (1020, COMM_SUCCESS, 0)
    pos, result, error = ph.read4ByteTxRx(port, 2, PRESENT_POSITION)
    assert result == COMM_SUCCESS and error == 0 and pos == ticks(0.5)


def test_firmware_rules_eeprom_limits_and_read_only(bus):
    emu, port, ph = bus
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, MODE, 3) == (COMM_SUCCESS, 7)          # EEPROM with torque on
    assert ph.write4ByteTxRx(port, 1, GOAL_POSITION, 5000) == (COMM_SUCCESS, 6)   # beyond the limit
    assert ph.write1ByteTxRx(port, 1, HW_ERROR, 0) == (COMM_SUCCESS, 7)      # read-only
    assert ph.write1ByteTxRx(port, 1, TORQUE, 0) == (COMM_SUCCESS, 0)
    assert ph.write1ByteTxRx(port, 1, MODE, 3) == (COMM_SUCCESS, 0)
    _, result, error = ph.readTxRx(port, 1, 140, 20)                         # past the table
    assert result == COMM_SUCCESS and error == 4


def test_sync_write_moves_the_plant_and_sync_read_reports_it(bus):
    emu, port, ph = bus
    for i in IDS:
        assert ph.write4ByteTxRx(port, i, 112, 200) == (COMM_SUCCESS, 0)     # profile velocity
        assert ph.write1ByteTxRx(port, i, TORQUE, 1) == (COMM_SUCCESS, 0)
    writer = GroupSyncWrite(port, ph, GOAL_POSITION, 4)
    for i in IDS:
        writer.addParam(i, list(ticks(0.2).to_bytes(4, "little")))
    assert writer.txPacket() == COMM_SUCCESS
    assert ph.ping(port, 1)[1] == COMM_SUCCESS        # answered after the sync write was applied
    assert emu.tables[3].get((116, 4)) == ticks(0.2)
    reader = GroupSyncRead(port, ph, PRESENT_POSITION, 4)
    for i in IDS:
        reader.addParam(i)
    # 0.7 rad at 200 x 0.229 rpm (4.8 rad/s) takes well under a second; read until all arrive
    for _ in range(200):
        assert reader.txRxPacket() == COMM_SUCCESS
        got = [reader.getData(i, PRESENT_POSITION, 4) for i in IDS]
        if got == [ticks(0.2)] * 3:
            break
        emu.plant.clock.sleep_until(emu.plant.clock.now() + 0.01)
    assert got == [ticks(0.2)] * 3
    assert emu.stats.sync_writes == 1


def test_bulk_read_answers_each_servo_its_own_field(bus):
    emu, port, ph = bus
    reader = GroupBulkRead(port, ph)
    assert reader.addParam(1, PRESENT_POSITION, 4) and reader.addParam(3, MODE, 1)
    assert reader.txRxPacket() == COMM_SUCCESS
    assert reader.getData(1, PRESENT_POSITION, 4) == ticks(0.0)
    assert reader.getData(3, MODE, 1) == 3


def test_an_absent_id_fails_the_whole_sync_read_and_getdata_returns_zero(bus):
    emu, port, ph = bus
    emu.set_faults(absent={2})
    reader = GroupSyncRead(port, ph, PRESENT_POSITION, 4)
    for i in IDS:
        reader.addParam(i)
    assert reader.txRxPacket() == COMM_RX_TIMEOUT
    assert not reader.isAvailable(1, PRESENT_POSITION, 4)
    assert reader.getData(1, PRESENT_POSITION, 4) == 0          # the SDK trap, reproduced
    assert ph.ping(port, 2)[1] == COMM_RX_TIMEOUT
    assert ph.ping(port, 1)[1] == COMM_SUCCESS


def test_corrupted_replies_fail_the_crc_check(bus):
    emu, port, ph = bus
    emu.set_faults(crc_error_rate=1.0)
    assert ph.ping(port, 1)[1] == COMM_RX_CORRUPT
    assert emu.stats.corrupted_replies == 1
    emu.set_faults()
    assert ph.ping(port, 1)[1] == COMM_SUCCESS


def test_garbage_before_replies_is_skipped_by_the_receiver(bus):
    emu, port, ph = bus
    emu.set_faults(garbage_rate=1.0, garbage_bytes=20)
    for _ in range(5):
        assert ph.read4ByteTxRx(port, 3, PRESENT_POSITION)[:2] == (ticks(-0.5), COMM_SUCCESS)
    assert emu.stats.garbage_sent == 100


def test_garbage_and_bad_crc_sent_to_the_emulator_never_stop_it(bus):
    emu, port, ph = bus
    port.writePort(bytes(range(256)) * 3)
    bad = bytearray.fromhex("FFFFFD0001030001194F")           # a PING with a wrong CRC
    port.writePort(bytes(bad))
    emu.plant.clock.sleep_until(emu.plant.clock.now() + 0.05)  # let the line go idle (rx reset)
    assert ph.ping(port, 1)[1] == COMM_SUCCESS
    assert emu.stats.dropped_bytes > 0 and emu.stats.bad_crc_in == 1


def test_latency_beyond_the_reply_timeout_times_out(bus):
    emu, port, ph = bus
    emu.set_faults(latency=REPLY_TIMEOUT + 0.1)
    assert ph.ping(port, 1)[1] == COMM_RX_TIMEOUT
    emu.set_faults(latency=0.0)
    assert ph.ping(port, 1)[1] == COMM_SUCCESS


def test_unplug_makes_the_port_fail(bus):
    emu, port, ph = bus
    emu.unplug()
    with pytest.raises((SerialException, OSError, termios.error)):
        for _ in range(3):
            ph.ping(port, 1)


def test_hardware_error_sets_the_alert_bit_and_drops_torque(bus):
    emu, port, ph = bus
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0)
    emu.set_hardware_error(1, HW_OVERLOAD)
    _, result, error = ph.ping(port, 1)
    assert result == COMM_SUCCESS and error & 0x80
    assert ph.read1ByteTxRx(port, 1, HW_ERROR)[0] == HW_OVERLOAD
    assert ph.read1ByteTxRx(port, 1, TORQUE)[0] == 0
    assert ph.write1ByteTxRx(port, 1, TORQUE, 1) == (COMM_SUCCESS, 0x81)    # refused while latched
    assert ph.reboot(port, 1)[0] == COMM_SUCCESS
    assert ph.read1ByteTxRx(port, 1, HW_ERROR)[:3] == (0, COMM_SUCCESS, 0)


def test_fault_settings_are_checked():
    with pytest.raises(ValueError, match="crc_error_rate must be a probability"):
        WireFaults(crc_error_rate=2.0)
    with pytest.raises(ValueError, match="latency must be"):
        WireFaults(latency=-1.0)
    plant = KinematicJointPlant(MonotonicClock(), {1: 0.0})
    with pytest.raises(ValueError, match="distinct servo ids"):
        DynamixelEmulator([1, 1], plant)
