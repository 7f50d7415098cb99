"""The ``can`` base driver against the ODrive emulator on a virtual wire: the wire's view of it.

Most tests run in lockstep (:mod:`fetchd.hil.odrive_lockstep`): time moves only
when the test steps it, and every frame of a step is handled before the next,
so a busy machine cannot stall the wheels past a deadline or the watchdog.
:func:`eventually` steps that clock until a condition holds, within a bound of
driver time. The latency test runs in real time (the monotonic clock, the
emulator on its own thread), as on the robot; so does the open failure without
an ODrive.
"""

from __future__ import annotations

import math

import pytest

from fetchd.clock import MonotonicClock
from fetchd.drivers.can.protocol import AxisError, AxisState, Cmd, ControlMode, InputMode
from fetchd.drivers.can.provider import CanProvider
from fetchd.drivers.registry import load_provider_class
from fetchd.drivers.types import FaultCode, HealthState
from fetchd.errors import ConfigError, DriverError
from fetchd.hil.can_wire import open_bus
from fetchd.hil.odrive_emulator import OVER_CURRENT
from fetchd.hil.odrive_latency import command_to_wire_latency
from fetchd.hil.odrive_rig import emulated_can_base, lockstep_can_base
from fetchd import config as config_mod

CLOCK = {}


def eventually(pred, timeout=2.0, what="condition"):
    """Step the rig's clock (10 ms at a time, at most ``timeout`` s) until ``pred()`` holds."""
    clock = CLOCK["clock"]
    end = clock.now() + timeout
    while True:
        value = pred()
        if value:
            return value
        if clock.now() >= end:
            pytest.fail(f"no {what} within {timeout} s of driver time")
        clock.sleep_until(clock.now() + 0.01)


@pytest.fixture
def rig():
    provider, clock = lockstep_can_base()
    CLOCK["clock"] = clock
    base = provider.create("base", clock)
    yield provider, provider.emulator, base, clock
    base.close()
    provider.close()
    assert clock.unsettled_steps == 0, "a frame the emulator sent never reached the driver"


@pytest.fixture
def realtime_rig():
    clock = MonotonicClock()
    provider = emulated_can_base(clock)
    base = provider.create("base", clock)
    yield provider, provider.emulator, base, clock
    base.close()
    provider.close()


def opened(rig):
    provider, emu, base, clock = rig
    base.open()
    return provider, emu, base, clock


def fault(base, *parts, code=None, timeout=2.0):
    def check():
        h = base.health()
        return h if h.state is HealthState.FAULT and all(p in h.reason for p in parts) else None
    h = eventually(check, timeout, f"a FAULT naming {parts}; last {base.health()}")
    if code is not None:
        assert h.code is code, h
    return h


def test_the_registry_builds_the_can_provider():
    assert load_provider_class("can") is CanProvider


def test_open_clears_errors_sets_velocity_passthrough_then_closed_loop(rig):
    _, emu, base, _ = opened(rig)
    for node in (0, 1):
        cmds = [r.cmd for r in emu.received if r.node == node][:4]
        assert cmds == [Cmd.CLEAR_ERRORS, Cmd.SET_CONTROLLER_MODE, Cmd.SET_INPUT_VEL, Cmd.SET_AXIS_STATE]
        mode = emu.frames(Cmd.SET_CONTROLLER_MODE, node)[0].signals
        assert mode == {"Control_Mode": ControlMode.VELOCITY_CONTROL, "Input_Mode": InputMode.PASSTHROUGH}
        assert emu.axis(node).closed_loop
    assert base.health().state is HealthState.OK


def test_close_sends_zero_then_idle_and_is_idempotent(rig):
    _, emu, base, _ = opened(rig)
    base.set_velocity(0.2, 0.0, base.clock.now() + 5.0)
    base.close()
    base.close()
    emu.poll()         # lockstep: the emulator takes the frames when polled
    for node in (0, 1):
        tail = [r for r in emu.received if r.node == node][-2:]
        assert tail[0].cmd == Cmd.SET_INPUT_VEL and tail[0].signals["Input_Vel"] == 0.0
        assert tail[1].cmd == Cmd.SET_AXIS_STATE and tail[1].signals["Axis_Requested_State"] == AxisState.IDLE
    assert not emu.axis(0).closed_loop and not emu.axis(1).closed_loop
    with pytest.raises(DriverError, match="not open"):
        base.odometry()


def test_stop_before_open_and_after_close_is_a_silent_no_op(rig):
    _, emu, base, _ = rig
    base.stop()
    emu.poll()
    assert len(emu.received) == 0
    base.open()
    base.close()
    emu.poll()
    n = len(emu.received)
    base.stop()
    emu.poll()
    assert len(emu.received) == n


def test_open_fails_clearly_when_no_odrive_answers():
    clock = MonotonicClock()
    provider = CanProvider({}, open_bus=lambda: open_bus("virtual", "nobody-home"))
    base = provider.create("base", clock)
    base.open_timeout = 0.2
    with pytest.raises(DriverError, match=r"left axis \(node 0\): no heartbeat; right axis \(node 1\): no heartbeat"):
        base.open()
    assert base.health().state is HealthState.FAULT
    base.stop()


def test_open_names_the_axis_that_refuses_closed_loop(rig):
    _, emu, base, _ = rig
    emu.inject_axis_error(1, OVER_CURRENT, persistent=True)
    base.open_timeout = 0.3
    with pytest.raises(DriverError, match=r"right axis \(node 1\): in IDLE with CURRENT_LIMIT_VIOLATION"):
        base.open()


def test_the_default_wire_is_socketcan_and_its_failure_is_a_driver_error():
    base = CanProvider({}).create("base", MonotonicClock())
    with pytest.raises(DriverError, match=r"cannot open CAN interface 'socketcan' channel 'can0'"):
        base.open()


def test_velocity_becomes_signed_wheel_speeds_from_the_description(rig):
    provider, emu, base, clock = opened(rig)
    r, sep = provider.robot.base.wheel_radius, provider.robot.base.wheel_separation
    base.set_velocity(0.2, 0.4, clock.now() + 1.0)
    circ = 2 * math.pi * r

    def newest(node):
        vel = emu.frames(Cmd.SET_INPUT_VEL, node)[-1].signals["Input_Vel"]
        return vel if vel != 0.0 else None

    left = eventually(lambda: newest(0), what="the left setpoint on the wire")
    right = eventually(lambda: newest(1), what="the right setpoint on the wire")
    assert left == pytest.approx((0.2 - 0.4 * sep / 2) / circ, rel=1e-6)
    assert right == pytest.approx(-(0.2 + 0.4 * sep / 2) / circ, rel=1e-6), "right_sign = -1"


def test_setpoints_are_resent_faster_than_the_odrive_watchdog_and_zeroed_at_the_deadline(rig):
    _, emu, base, clock = opened(rig)
    start = clock.now()
    base.set_velocity(0.1, 0.0, start + 1.2)
    clock.sleep_until(start + 1.6)
    sent = [r for r in emu.frames(Cmd.SET_INPUT_VEL, 0) if r.stamp >= start]
    first = next(i for i, r in enumerate(sent) if r.signals["Input_Vel"] != 0.0)
    sent = sent[first:]        # from the command on (a resend of the old zero may precede it)
    moving = [r for r in sent if r.signals["Input_Vel"] != 0.0]
    zero = [r for r in sent if r.signals["Input_Vel"] == 0.0]
    gaps = [b.stamp - a.stamp for a, b in zip(sent, sent[1:])]
    # resent every watchdog_timeout / 5 (0.1 s), to the clock's 5 ms step
    assert max(gaps) <= base.watchdog_timeout / 5 + 0.006, gaps
    assert len(moving) == pytest.approx(1.2 / (base.watchdog_timeout / 5), abs=1)
    assert zero and zero[0].stamp == pytest.approx(start + 1.2, abs=0.006)
    assert all(r.stamp > start + 1.19 for r in zero)
    assert emu.axis(0).closed_loop, "resent zeros keep feeding the watchdog after the deadline"
    assert base.health().state is HealthState.OK


def test_a_watchdog_trip_is_named_and_stop_rearms_the_axis(rig):
    _, emu, base, _ = opened(rig)
    emu.inject_axis_error(0, AxisError.WATCHDOG_TIMER_EXPIRED)
    h = fault(base, "left axis (node 0): WATCHDOG_TIMER_EXPIRED", code=FaultCode.DEVICE_ERROR)
    assert h.reason.startswith("can base: ")
    base.stop()
    eventually(lambda: base.health().state is HealthState.OK, what="re-armed")
    assert emu.axis(0).closed_loop


def test_a_persistent_over_current_stays_a_fault_after_stop(rig):
    _, emu, base, _ = opened(rig)
    emu.inject_axis_error(1, OVER_CURRENT, persistent=True)
    fault(base, "right axis (node 1): CURRENT_LIMIT_VIOLATION")
    base.stop()
    clears = len(emu.frames(Cmd.CLEAR_ERRORS, 1))
    eventually(lambda: len(emu.frames(Cmd.CLEAR_ERRORS, 1)) >= clears, what="the re-arm")
    fault(base, "right axis (node 1): CURRENT_LIMIT_VIOLATION")
    base.stop()    # within REARM_INTERVAL: no second re-arm
    assert len(emu.frames(Cmd.CLEAR_ERRORS, 1)) == clears


def test_a_silent_node_is_stale_and_named(rig):
    _, emu, base, _ = opened(rig)
    emu.silence(1)
    fault(base, "right axis (node 1): no heartbeat for", code=FaultCode.STALE)


def test_error_frames_are_a_fault_until_the_bus_is_quiet_again(rig):
    _, emu, base, _ = opened(rig)
    emu.send_error_frames(2)
    fault(base, "CAN error frames", code=FaultCode.DEVICE_ERROR)
    eventually(lambda: base.health().state is HealthState.OK, what="the error window to pass")
    assert base.wire_stats()["error_frames"] == 2


def test_bus_off_fails_sends_and_recovers(rig):
    _, emu, base, clock = opened(rig)
    emu.bus_off()
    fault(base, "bus-off", code=FaultCode.DEVICE_ERROR)
    base.set_velocity(0.1, 0.0, clock.now() + 0.5)   # no exception into the control loop
    assert base.wire_stats()["send_failed"] >= 2
    emu.bus_off(False)
    eventually(lambda: base.health().state is not HealthState.OK or None, what="the sends to resume")
    base.stop()
    eventually(lambda: base.health().state is HealthState.OK, 3.0, "recovery after bus-off")


def test_a_wrong_node_id_names_the_silent_axis_and_the_stranger(rig):
    _, emu, base, _ = opened(rig)
    emu.wrong_node_id(0, 7)
    fault(base, "left axis (node 0): no heartbeat", "unexpected node id(s) 7")


def test_odometry_follows_the_wheels_and_is_stamped_at_reception(rig):
    _, emu, base, clock = opened(rig)
    t0 = clock.now()
    while clock.now() < t0 + 0.6 - 1e-9:
        base.set_velocity(0.0, 1.0, clock.now() + 0.3)
        clock.sleep_until(clock.now() + 0.05)
    base.stop()
    clock.sleep_until(clock.now() + 0.1)
    odo = base.odometry()
    assert odo.angular == 0.0
    # float32 on the wire: micro-radians
    assert odo.pose.theta == pytest.approx(0.6, abs=1e-4)
    assert math.hypot(odo.pose.x, odo.pose.y) < 1e-6
    assert clock.now() - odo.stamp <= 0.01 + 1e-9, "encoder estimates every 10 ms, stamped on arrival"


def test_command_to_wire_latency_is_measured_in_real_time(realtime_rig):
    provider, emu, base, _ = opened(realtime_rig)
    stats = command_to_wire_latency(base, emu, 0, lambda v, w: provider.geometry.wheel_rev_s(v, w)[0],
                                    samples=100, timeout=5.0)
    assert stats["samples"] == 100
    assert 0 < stats["p50"] <= stats["p99"] <= stats["max"]
    assert stats["p50"] < 0.005


def test_wheel_signs_must_be_plus_or_minus_one():
    with pytest.raises(ConfigError, match=r"can.left_sign = 0: must be 1 or -1"):
        config_mod.merge(config_mod.defaults(), {"can": {"left_sign": 0}})


def test_equal_node_ids_are_refused():
    with pytest.raises(DriverError, match="must differ"):
        CanProvider({"can": {"left_node": 2, "right_node": 2}}).create("base", MonotonicClock())
