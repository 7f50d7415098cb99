"""The CANSimple codec, the axis supervision, odometry and the receive gate, on plain numbers."""

from __future__ import annotations

import math
import random
import struct

import can
import pytest

from fetchd.drivers.can.axis import AxisMonitor
from fetchd.drivers.can.odometry import DiffDriveOdometry, WheelGeometry
from fetchd.drivers.can.protocol import AxisError, Cmd, FrameError, arbitration_id, codec, dbc_path
from fetchd.drivers.can.receiver import Receiver
from fetchd.drivers.types import FaultCode, HealthState

C = codec()


def test_the_pinned_dbc_is_odrive_can_s_0_6_10():
    assert dbc_path().endswith("odrive-cansimple-0.6.10.dbc")
    with pytest.raises(ValueError, match="supported: 0.6"):
        dbc_path("0.5")


def test_set_input_vel_is_two_little_endian_floats_at_node_shifted_id():
    arb, data = C.encode(5, Cmd.SET_INPUT_VEL, {"Input_Vel": 1.5, "Input_Torque_FF": -0.25})
    assert arb == (5 << 5) | 0x0D
    assert data == struct.pack("<ff", 1.5, -0.25)
    frame = C.decode(arb, data)
    assert (frame.node, frame.cmd, dict(frame.signals)) == (5, Cmd.SET_INPUT_VEL,
                                                            {"Input_Vel": 1.5, "Input_Torque_FF": -0.25})


def test_heartbeat_layout_matches_the_0_6_docs():
    arb, data = C.encode(1, Cmd.HEARTBEAT, {"Axis_Error": AxisError.WATCHDOG_TIMER_EXPIRED, "Axis_State": 8,
                                           "Procedure_Result": 3, "Trajectory_Done_Flag": 1})
    assert arb == 0x21
    assert data == struct.pack("<IBBB", 0x01000000, 8, 3, 1) + bytes(1)


@pytest.mark.parametrize("arb,data,extended,kind", [
    ((1 << 5) | Cmd.HEARTBEAT, bytes(7), False, "dlc"),
    ((1 << 5) | Cmd.GET_ENCODER_ESTIMATES, bytes(9), False, "dlc"),
    ((1 << 5) | 0x1E, bytes(8), False, "unknown"),
    (0x1ABCDEF, bytes(8), True, "extended"),
    ((1 << 5) | Cmd.GET_ENCODER_ESTIMATES, struct.pack("<ff", math.nan, 0.0), False, "nonfinite"),
    ((1 << 5) | Cmd.GET_ENCODER_ESTIMATES, struct.pack("<ff", 0.0, math.inf), False, "nonfinite"),
])
def test_invalid_frames_raise_frame_error_with_their_kind(arb, data, extended, kind):
    with pytest.raises(FrameError) as info:
        C.decode(arb, data, extended=extended)
    assert info.value.kind == kind


def test_error_bits_are_named_with_0_6_values():
    assert C.error_names(AxisError.WATCHDOG_TIMER_EXPIRED | AxisError.CURRENT_LIMIT_VIOLATION) == [
        "CURRENT_LIMIT_VIOLATION", "WATCHDOG_TIMER_EXPIRED"]
    assert C.error_names(0x80000000) == ["0x80000000"]
    assert C.state_name(8) == "CLOSED_LOOP_CONTROL"
    with pytest.raises(ValueError, match=r"\[0, 63\]"):
        arbitration_id(64, Cmd.HEARTBEAT)


# -- supervision ----------------------------------------------------------------------------------

def monitor():
    m = AxisMonitor("left", 0, C, heartbeat_timeout=0.3)
    m.reset(10.0)
    return m


def test_a_healthy_axis_has_no_verdict():
    m = monitor()
    m.heartbeat(10.1, 0, 8, 0, True)
    m.encoder(10.1, 0.0, 0.0)
    assert m.health(10.2, armed=True) is None


def test_silence_longer_than_the_timeout_is_stale_and_names_the_axis():
    m = monitor()
    assert m.health(10.3, armed=True) is None or m.health(10.3, armed=True).code is FaultCode.STALE
    m.heartbeat(10.1, 0, 8, 0, True)
    m.encoder(10.1, 0.0, 0.0)
    h = m.health(10.45, armed=True)
    assert h.state is HealthState.FAULT and h.code is FaultCode.STALE
    assert h.reason == "left axis (node 0): no heartbeat for 0.35 s (heartbeat_timeout 0.30 s)"


def test_an_axis_error_is_named_with_the_disarm_reason():
    m = monitor()
    m.heartbeat(10.1, AxisError.WATCHDOG_TIMER_EXPIRED | AxisError.DC_BUS_OVER_CURRENT, 1, 0, True)
    m.error_report(0, AxisError.DC_BUS_OVER_CURRENT)
    m.encoder(10.1, 0.0, 0.0)
    h = m.health(10.2, armed=True)
    assert h.code is FaultCode.DEVICE_ERROR
    assert h.reason == ("left axis (node 0): DC_BUS_OVER_CURRENT|WATCHDOG_TIMER_EXPIRED "
                        "(disarm reason DC_BUS_OVER_CURRENT)")


def test_idle_is_a_fault_only_while_armed():
    m = monitor()
    m.heartbeat(10.1, 0, 1, 0, True)
    m.encoder(10.1, 0.0, 0.0)
    assert m.health(10.2, armed=False) is None
    assert m.health(10.2, armed=True).reason == "left axis (node 0): in IDLE, not CLOSED_LOOP_CONTROL"


def test_missing_encoder_estimates_are_stale():
    m = monitor()
    m.heartbeat(10.35, 0, 8, 0, True)
    assert "no encoder estimate for 0.40 s" in m.health(10.4, armed=True).reason


# -- odometry -------------------------------------------------------------------------------------

GEOM = WheelGeometry(radius=0.05, separation=0.3, left_sign=1, right_sign=-1)


def test_wheel_speeds_and_twist_are_inverse_with_signs():
    left, right = GEOM.wheel_rev_s(0.2, 0.5)
    circ = 2 * math.pi * 0.05
    assert left == pytest.approx((0.2 - 0.075) / circ) and right == pytest.approx(-(0.2 + 0.075) / circ)
    assert GEOM.twist(left, right) == pytest.approx((0.2, 0.5))


def test_odometry_integrates_an_arc_from_paired_position_samples():
    odo = DiffDriveOdometry(GEOM, 0.0)
    v, w, dt, steps = 0.3, 0.6, 0.01, 200
    lv, rv = GEOM.wheel_rev_s(v, w)
    for i in range(steps + 1):
        t = i * dt
        odo.sample(0, t, lv * t, lv)
        odo.sample(1, t, rv * t, rv)
    pose = odo.read().pose
    T, r = steps * dt, v / w
    assert pose.x == pytest.approx(r * math.sin(w * T), abs=1e-4)
    assert pose.y == pytest.approx(r * (1 - math.cos(w * T)), abs=1e-4)
    assert pose.theta == pytest.approx(w * T, abs=1e-9)
    assert (odo.read().linear, odo.read().angular) == pytest.approx((v, w))
    assert odo.read().stamp == pytest.approx(T)


def test_one_wheel_reporting_alone_does_not_move_the_pose():
    odo = DiffDriveOdometry(GEOM, 0.0)
    odo.sample(0, 0.0, 0.0, 0.0)
    odo.sample(1, 0.0, 0.0, 0.0)
    for i in range(10):
        odo.sample(0, 0.01 * i, 0.1 * i, 1.0)
    assert odo.read().pose.x == 0.0
    odo.sample(1, 0.1, -0.9, -1.0)
    assert odo.read().pose.x == pytest.approx(0.9 * 2 * math.pi * 0.05, abs=1e-12)


# -- the receive gate -----------------------------------------------------------------------------

class _Port:
    failure = None


def receiver():
    axes = [AxisMonitor("left", 0, C, 0.3), AxisMonitor("right", 1, C, 0.3)]
    for a in axes:
        a.reset(0.0)
    odo = DiffDriveOdometry(GEOM, 0.0)
    errors = []
    rx = Receiver(_Port(), C, axes, odo, lambda: 0.0, errors.append)
    return rx, axes, odo, errors


def msg(arb, data, **kw):
    return can.Message(arbitration_id=arb, data=data, is_extended_id=kw.pop("ext", False), **kw)


def test_frames_route_to_their_axis_and_a_new_error_asks_for_get_error():
    rx, axes, odo, errors = receiver()
    arb, data = C.encode(1, Cmd.HEARTBEAT, {"Axis_Error": 0x1000, "Axis_State": 1,
                                           "Procedure_Result": 0, "Trajectory_Done_Flag": 0})
    rx.accept(msg(arb, data), 1.0)
    rx.accept(msg(arb, data), 1.1)
    assert axes[1].last_heartbeat.axis_error == 0x1000 and axes[0].last_heartbeat is None
    assert errors == [axes[1]], "Get_Error is asked once per new error, not per heartbeat"
    arb, data = C.encode(0, Cmd.GET_ENCODER_ESTIMATES, {"Pos_Estimate": 2.0, "Vel_Estimate": 1.0})
    rx.accept(msg(arb, data), 1.2)
    assert axes[0].last_encoder.pos_rev == 2.0 and axes[0].last_encoder.stamp == 1.2


def test_error_frames_and_bus_off_are_remembered():
    rx, *_ = receiver()
    rx.accept(can.Message(arbitration_id=0x88, is_error_frame=True, data=bytes(8)), 2.0)
    assert rx.error_frames == 1 and rx.last_error_frame == 2.0 and rx.bus_off_since is None
    rx.accept(can.Message(arbitration_id=0x40, is_error_frame=True, data=bytes(8)), 2.5)
    assert rx.bus_off_since == 2.5
    arb, data = C.encode(0, Cmd.GET_ENCODER_ESTIMATES, {"Pos_Estimate": 0.0, "Vel_Estimate": 0.0})
    rx.accept(msg(arb, data), 2.6)
    assert rx.bus_off_since is None, "a node getting through ends the bus-off"


def test_random_garbage_is_counted_and_never_raises():
    rx, axes, odo, _ = receiver()
    rng = random.Random(1234)
    for _ in range(3000):
        ext = rng.random() < 0.1
        arb = rng.randrange(1 << 29) if ext else rng.randrange(1 << 11)
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(9)))
        rx.accept(msg(arb, data, ext=ext, is_remote_frame=rng.random() < 0.05), 1.0)
    counts = rx.snapshot()
    assert counts["frames"] + sum(counts["dropped"].values()) == 3000
    assert {"dlc", "unknown", "extended", "foreign_node", "host_command"} <= set(counts["dropped"])
    pose = odo.read().pose
    assert all(math.isfinite(v) for v in (pose.x, pose.y, pose.theta))
