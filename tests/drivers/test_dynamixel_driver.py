"""The dynamixel driver over the emulated bus: set-up, the port lock, and each wire fault's FAULT.

Every wait here is on the bus's own tick condition (``wait_ticks``) or on a
predicate checked once per tick, never a guessed sleep; and every "is healthy"
is such a wait too, because on a loaded machine the scheduler can stall the
emulator thread long enough for a healthy bus to look stale for a moment. The reply
budget is raised to 0.1 s: the emulator shares this process (and a loaded
machine); the faults that must time out exceed it with margin.
"""

from __future__ import annotations

import math

import pytest

from fetchd.description import DEFAULT
from fetchd.drivers.dynamixel import control_table as ct
from fetchd.drivers.dynamixel.provider import DynamixelProvider
from fetchd.drivers.types import FaultCode, HealthState
from fetchd.errors import ConfigError, DriverError
from fetchd.hil.dynamixel_emulator import HW_OVERLOAD
from fetchd.hil.dynamixel_plant import KinematicJointPlant

from .dynamixel_rig import GRIPPER_ID, emulated

REPLY = 0.1


@pytest.fixture
def rig():
    provider, clock = emulated(read_timeout=REPLY)
    devices = []

    def make(kind, open_it=True):
        device = provider.create(kind, clock)
        if open_it:
            device.open()
        devices.append(device)
        return device

    try:
        yield provider, clock, make
    finally:
        for d in devices:
            d.close()
        provider.close()


def until(provider, predicate, ticks=200):
    """True once ``predicate()`` holds, checked after each I/O tick (at most ``ticks`` of them)."""
    return until_bus(provider, provider.clock_, predicate, ticks)


def test_open_sets_position_mode_profiles_and_torque_then_close_releases(rig):
    provider, clock, make = rig
    arm = make("arm")
    emu = provider.emulator
    for i, name in zip((1, 2, 3, 4, 5), arm.joint_names):
        t = emu.tables[i]
        assert t.get(ct.OPERATING_MODE) == ct.POSITION_CONTROL and t.torque_on
        speed = DEFAULT.arm.limits[name].max_velocity
        assert t.get(ct.PROFILE_VELOCITY) == math.floor(speed / ct.RAD_S_PER_VEL_UNIT)
        assert t.get(ct.PROFILE_ACCELERATION) == round(speed / 0.1 / ct.RAD_S2_PER_ACC_UNIT)
        assert t.get(ct.GOAL_POSITION) == t.get(ct.PRESENT_POSITION)
        assert arm.limits[name].max_velocity <= speed
    assert not emu.tables[7].torque_on, "the head's servos are not the arm's to switch on"
    arm.close()
    assert not any(emu.tables[i].torque_on for i in (1, 2, 3, 4, 5, 6))
    again = make("arm")          # the port lock went with the close
    assert until(provider, lambda: again.health().state is HealthState.OK), again.health()


def test_the_port_is_locked_against_a_second_driver(rig):
    provider, clock, make = rig
    make("head")
    other = DynamixelProvider({"dynamixel": {"port": provider.emulator.port}})
    try:
        with pytest.raises(DriverError, match="in use by another process"):
            other.create("arm", clock).open()
    finally:
        other.close()


def test_a_servo_missing_at_open_is_named(rig):
    provider, clock, make = rig
    provider.emulator.set_faults(absent={3})
    with pytest.raises(DriverError, match=r"arm: joint 'elbow' \(id 3\) .*ping failed"):
        make("arm")
    assert not any(provider.emulator.tables[i].torque_on for i in (1, 2)), "half-set-up servos left on"
    head = make("head")
    assert until(provider, lambda: head.health().state is HealthState.OK), head.health()


def test_a_servo_lost_mid_run_is_named_and_the_rest_stay_fresh(rig):
    provider, clock, make = rig
    arm, head = make("arm"), make("head")
    provider.emulator.set_faults(absent={3})
    assert until(provider, lambda: "elbow" in arm.health().reason), arm.health()
    h = arm.health()
    assert h.code is FaultCode.DEVICE_ERROR
    assert "joint 'elbow' (id 3) does not answer" in h.reason and "no status packet" in h.reason
    before = head.state().stamp
    assert until(provider, lambda: head.state().stamp > before + 0.05)
    assert until(provider, lambda: head.health().state is HealthState.OK), head.health()
    provider.emulator.set_faults()
    assert until(provider, lambda: arm.health().state is HealthState.OK, ticks=400), arm.health()


@pytest.mark.parametrize("faults, words", [
    ({"crc_error_rate": 1.0}, "Incorrect status packet"),
    ({"latency": REPLY + 0.15}, "no status packet"),
])
def test_a_failing_wire_is_a_fault_that_clears_when_the_wire_heals(rig, faults, words):
    provider, clock, make = rig
    arm = make("arm")
    provider.emulator.set_faults(**faults)
    assert until(provider, lambda: arm.health().state is HealthState.FAULT)
    assert until(provider, lambda: words in arm.health().reason), arm.health()
    assert provider.bus(clock).stats.sync_read_failures > 0
    provider.emulator.set_faults()
    assert until(provider, lambda: arm.health().state is HealthState.OK, ticks=400), arm.health()


def test_garbage_on_the_line_is_survived(rig):
    provider, clock, make = rig
    arm = make("arm")
    provider.emulator.set_faults(garbage_rate=1.0, garbage_bytes=16)
    start = arm.joint_state().stamp
    assert until(provider, lambda: arm.joint_state().stamp > start + 0.1)
    assert until(provider, lambda: arm.health().state is HealthState.OK), arm.health()
    assert provider.emulator.stats.garbage_sent > 0


def test_unplugging_is_a_fault_naming_the_port_and_stop_close_still_work(rig):
    provider, clock, make = rig
    arm, head = make("arm"), make("head")
    provider.emulator.unplug()
    assert until(provider, lambda: arm.health().state is HealthState.FAULT)
    for h in (arm.health(), head.health()):
        assert h.code is FaultCode.DEVICE_ERROR
        assert f"serial port {provider.settings.port} is gone" in h.reason
    arm.stop()
    head.stop()
    arm.close()
    head.close()
    assert provider.bus(clock).stats.port_errors >= 1


def test_a_hardware_error_names_the_joint_and_the_bits(rig):
    provider, clock, make = rig
    arm = make("arm")
    provider.emulator.set_hardware_error(2, HW_OVERLOAD)
    assert until(provider, lambda: arm.health().state is HealthState.FAULT)
    h = arm.health()
    assert h.code is FaultCode.DEVICE_ERROR
    assert "joint 'shoulder' (id 2) reports a hardware error: overload (0x20)" in h.reason


def test_gripper_effort_is_the_present_current(rig):
    provider, clock, make = rig
    arm = make("arm")
    provider.plant.set_load(GRIPPER_ID, 0.5)
    assert until(provider, lambda: abs(arm.gripper().effort - 0.5) < ct.AMP_PER_CURRENT_UNIT)


def test_one_goal_sync_write_per_tick(rig):
    provider, clock, make = rig
    make("arm")
    make("head")
    bus, emu = provider.bus(clock), provider.emulator
    assert bus.wait_ticks(2)
    w0, t0 = emu.stats.sync_writes, bus.stats.ticks
    assert bus.wait_ticks(20)
    assert abs((emu.stats.sync_writes - w0) - (bus.stats.ticks - t0)) <= 1


def test_stop_holds_at_the_present_position_not_the_target():
    # a plant slowed to 0.5 rad/s, so that even a scheduler stall of a second on a loaded
    # machine leaves the joint far from its target when stop() lands
    provider, clock = emulated(read_timeout=REPLY, max_speed=0.5)
    try:
        arm = provider.create("arm", clock)
        arm.open()
        arm.set_joint_targets({"waist": 2.0}, clock.now() + 10.0)
        assert until(provider, lambda: arm.joint_state().as_dict()["waist"] > 0.2)
        arm.stop()

        def goal():
            return ct.ticks_to_rad(provider.emulator.tables[1].get(ct.GOAL_POSITION))

        assert until(provider, lambda: goal() < 1.5)   # a sync write is unanswered: wait for it to land
        assert goal() > 0.2
        assert until(provider, lambda: abs(arm.joint_state().as_dict()["waist"] - goal()) < 1e-6)
        arm.close()
    finally:
        provider.close()


class _WildPlant(KinematicJointPlant):
    """Reports an impossible position for one servo: what a confused or lying wire looks like."""

    def measure(self, servo_id):
        pos, vel, cur = super().measure(servo_id)
        return (1000.0, vel, cur) if servo_id == 4 and self.wild else (pos, vel, cur)


def test_implausible_wire_data_is_rejected_and_counted_never_trusted(rig):
    provider, clock, make = rig
    plant = _WildPlant(clock, {i: 0.0 for i in provider.emulator.tables})
    plant.wild = False
    provider.emulator.plant = plant
    arm = make("arm")
    plant.wild = True
    assert until(provider, lambda: arm.health().state is HealthState.FAULT)
    assert "joint 'wrist_pitch' (id 4)" in arm.health().reason
    assert provider.bus(clock).stats.rejected_replies > 0
    assert all(abs(p) < math.pi for p in arm.joint_state().position)


@pytest.mark.parametrize("settings, words", [
    ({"arm_ids": [1, 2, 3]}, "names 3 servos, but the robot description's arm has 5 joints"),
    ({"pan_id": 3}, r"servo id\(s\) \[3\] are used twice"),
    ({"gripper_open_deg": -40.0}, "closed and open servo angles must differ"),
])
def test_bad_config_is_refused_before_any_wire_is_touched(settings, words):
    with pytest.raises(ConfigError, match=words):
        DynamixelProvider({"dynamixel": settings})


def test_a_replugged_port_is_reopened_and_the_servos_hold_where_they_are(tmp_path):
    """udev gives the U2D2 a stable name (a symlink); replugging points it at a new tty."""
    first, clock = emulated(start={1: 0.4})
    link = tmp_path / "dynamixel"
    link.symlink_to(first.emulator.port)
    provider = DynamixelProvider({"dynamixel": {"port": str(link), "read_timeout": REPLY}})
    second = None
    try:
        arm = provider.create("arm", clock)
        arm.open()
        first.emulator.unplug()
        assert until_bus(provider, clock, lambda: "is gone" in arm.health().reason)
        second, _ = emulated(start={1: -0.3})
        link.unlink()
        link.symlink_to(second.emulator.port)
        assert until_bus(provider, clock, lambda: arm.health().state is HealthState.OK, ticks=600), \
            arm.health()
        assert provider.bus(clock).stats.reconnects == 1
        assert arm.joint_state().as_dict()["waist"] == pytest.approx(-0.3, abs=ct.RAD_PER_TICK)
        assert second.emulator.tables[1].torque_on
        arm.close()
    finally:
        provider.close()
        first.close()
        if second is not None:
            second.close()


def until_bus(provider, clock, predicate, ticks=200):
    bus = provider.bus(clock)
    for _ in range(ticks):
        if predicate():
            return True
        assert bus.wait_ticks(1, timeout=5.0), "the bus stopped ticking"
    return predicate()
