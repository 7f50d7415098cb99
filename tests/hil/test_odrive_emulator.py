"""The ODrive emulator on a manual clock, stepped by hand: the 0.6 rules, exactly.

A second bus on the same virtual channel plays the host; ``poll()`` runs the
emulator without its thread, so every time in here is the test's.
"""

from __future__ import annotations

import math

import can
import pytest

from fetchd.clock import ManualClock
from fetchd.drivers.can.protocol import AxisError, AxisState, Cmd, ControlMode, InputMode, codec
from fetchd.hil.can_wire import open_bus
from fetchd.hil.odrive_axis import AxisConfig, EmulatedAxis
from fetchd.hil.odrive_emulator import CAN_ERR_BUSOFF, OVER_CURRENT, OdriveEmulator
from fetchd.hil.odrive_plant import KinematicWheelPlant

C = codec()


@pytest.fixture
def wire(request):
    channel = f"emu-test-{request.node.name}"
    clock = ManualClock(10.0)
    plant = KinematicWheelPlant(clock, [3, 4])
    emu = OdriveEmulator(open_bus("virtual", channel), [3, 4], plant, clock,
                         config=AxisConfig(watchdog_timeout=0.5))
    host = open_bus("virtual", channel)
    yield clock, emu, host, plant
    host.shutdown()
    emu.close()


def send(host, node, cmd, signals=None, remote=False):
    if remote:
        host.send(can.Message(arbitration_id=(node << 5) | cmd, is_extended_id=False,
                              is_remote_frame=True, dlc=C.length(cmd)))
        return
    arb, data = C.encode(node, cmd, signals or {})
    host.send(can.Message(arbitration_id=arb, data=data, is_extended_id=False))


def drain(host):
    """Every frame the emulator sent so far, decoded: [(node, cmd, signals)]; error frames as 'error'."""
    out = []
    while (msg := host.recv(0.0)) is not None:
        if msg.is_error_frame:
            out.append(("error", msg.arbitration_id, None))
        else:
            f = C.decode(msg.arbitration_id, bytes(msg.data))
            out.append((f.node, f.cmd, dict(f.signals)))
    return out


def arm(host, node, vel=0.0):
    send(host, node, Cmd.CLEAR_ERRORS, {"Identify": 0})
    send(host, node, Cmd.SET_CONTROLLER_MODE, {"Control_Mode": ControlMode.VELOCITY_CONTROL,
                                               "Input_Mode": InputMode.PASSTHROUGH})
    send(host, node, Cmd.SET_AXIS_STATE, {"Axis_Requested_State": AxisState.CLOSED_LOOP_CONTROL})
    send(host, node, Cmd.SET_INPUT_VEL, {"Input_Vel": vel, "Input_Torque_FF": 0.0})


def heartbeats(frames, node):
    return [s for n, c, s in frames if n == node and c == Cmd.HEARTBEAT]


def test_closed_loop_drives_the_plant_and_encoders_report_it(wire):
    clock, emu, host, plant = wire
    arm(host, 3, vel=2.0)
    emu.poll()
    assert emu.axis(3).state == AxisState.CLOSED_LOOP_CONTROL
    assert emu.axis(4).state == AxisState.IDLE
    clock.advance(0.25)
    emu.poll()
    frames = drain(host)
    enc = [s for n, c, s in frames if n == 3 and c == Cmd.GET_ENCODER_ESTIMATES][-1]
    assert enc["Pos_Estimate"] == pytest.approx(0.5, abs=1e-6)
    assert enc["Vel_Estimate"] == pytest.approx(2.0)
    assert heartbeats(frames, 3)[-1]["Axis_State"] == AxisState.CLOSED_LOOP_CONTROL
    assert heartbeats(frames, 4)[-1]["Axis_State"] == AxisState.IDLE
    assert plant.measure(4) == (0.0, 0.0)


def test_cyclic_messages_come_at_their_rates(wire):
    clock, emu, host, _ = wire
    for _ in range(100):           # one second in 10 ms steps
        emu.poll()
        clock.advance(0.01)
    frames = drain(host)
    for node in (3, 4):
        assert len(heartbeats(frames, node)) == 10
        assert len([1 for n, c, _ in frames if n == node and c == Cmd.GET_ENCODER_ESTIMATES]) == 100


def test_watchdog_trips_after_its_timeout_and_set_input_vel_feeds_it(wire):
    clock, emu, host, plant = wire
    arm(host, 3, vel=1.0)
    emu.poll()
    for _ in range(10):            # fed every 0.2 s for 2 s: no trip
        clock.advance(0.2)
        send(host, 3, Cmd.SET_INPUT_VEL, {"Input_Vel": 1.0, "Input_Torque_FF": 0.0})
        emu.poll()
    assert emu.axis(3).closed_loop
    clock.advance(0.5)
    emu.poll()
    assert emu.axis(3).closed_loop, "exactly the timeout is not yet a trip"
    clock.advance(0.001)
    emu.poll()
    axis = emu.axis(3)
    assert axis.state == AxisState.IDLE and axis.axis_error == AxisError.WATCHDOG_TIMER_EXPIRED
    assert plant.measure(3)[1] == 0.0
    # closed loop is refused until Clear_Errors
    send(host, 3, Cmd.SET_AXIS_STATE, {"Axis_Requested_State": AxisState.CLOSED_LOOP_CONTROL})
    emu.poll()
    assert axis.state == AxisState.IDLE and axis.procedure_result == 3
    arm(host, 3)
    emu.poll()
    assert axis.closed_loop and axis.axis_error == 0


def test_other_frames_do_not_feed_the_0_6_watchdog(wire):
    clock, emu, host, _ = wire
    arm(host, 3)
    emu.poll()
    clock.advance(0.3)
    send(host, 3, Cmd.SET_CONTROLLER_MODE, {"Control_Mode": 2, "Input_Mode": 1})
    send(host, 3, Cmd.GET_ERROR, remote=True)
    emu.poll()
    clock.advance(0.3)
    emu.poll()
    assert emu.axis(3).axis_error == AxisError.WATCHDOG_TIMER_EXPIRED


def test_get_error_answers_a_remote_frame_with_the_disarm_reason(wire):
    clock, emu, host, _ = wire
    emu.inject_axis_error(4, OVER_CURRENT)
    drain(host)
    send(host, 4, Cmd.GET_ERROR, remote=True)
    emu.poll()
    replies = [s for n, c, s in drain(host) if n == 4 and c == Cmd.GET_ERROR]
    assert replies == [{"Active_Errors": OVER_CURRENT, "Disarm_Reason": OVER_CURRENT}]


def test_estop_latches_and_vel_ramp_ramps():
    axis = EmulatedAxis(0, 0.0, AxisConfig(vel_ramp_rate=2.0))
    axis.handle(Cmd.SET_CONTROLLER_MODE, {"Control_Mode": 2, "Input_Mode": InputMode.VEL_RAMP}, 0.0)
    axis.handle(Cmd.SET_AXIS_STATE, {"Axis_Requested_State": 8}, 0.0)
    axis.handle(Cmd.SET_INPUT_VEL, {"Input_Vel": 1.0, "Input_Torque_FF": 0.0}, 0.0)
    axis.tick(0.25)
    assert axis.output_velocity() == pytest.approx(0.5)
    axis.handle(Cmd.SET_INPUT_VEL, {"Input_Vel": 1.0, "Input_Torque_FF": 0.0}, 0.4)
    axis.tick(0.5)
    assert axis.output_velocity() == pytest.approx(1.0)
    axis.handle(Cmd.ESTOP, {}, 0.6)
    assert axis.state == AxisState.IDLE and axis.axis_error == AxisError.ESTOP_REQUESTED
    assert axis.output_velocity() == 0.0


def test_a_setpoint_over_the_velocity_limit_disarms():
    axis = EmulatedAxis(0, 0.0, AxisConfig(vel_limit=5.0))
    axis.handle(Cmd.SET_AXIS_STATE, {"Axis_Requested_State": 8}, 0.0)
    axis.handle(Cmd.SET_INPUT_VEL, {"Input_Vel": 6.0, "Input_Torque_FF": 0.0}, 0.0)
    assert axis.axis_error == AxisError.VELOCITY_LIMIT_VIOLATION and not axis.closed_loop


def test_silence_stops_every_frame_of_one_node_and_it_hears_nothing(wire):
    clock, emu, host, _ = wire
    emu.silence(3)
    arm(host, 3)
    for _ in range(30):
        clock.advance(0.01)
        emu.poll()
    frames = drain(host)
    assert not [f for f in frames if f[0] == 3]
    assert heartbeats(frames, 4)
    assert emu.axis(3).state == AxisState.IDLE and emu.dropped["silent"] == 4
    emu.silence(3, False)
    clock.advance(0.1)
    emu.poll()
    assert heartbeats(drain(host), 3)


def test_wrong_node_id_answers_and_listens_under_the_other_id(wire):
    clock, emu, host, _ = wire
    emu.wrong_node_id(3, 9)
    arm(host, 3)                          # addressed to its real id: nobody hears it
    emu.poll()
    assert emu.axis(3).state == AxisState.IDLE
    arm(host, 9)
    clock.advance(0.1)
    emu.poll()
    assert emu.axis(3).closed_loop
    nodes = {n for n, c, _ in drain(host)}
    assert nodes == {9, 4}
    emu.wrong_node_id(3, None)
    clock.advance(0.1)
    emu.poll()
    assert {n for n, c, _ in drain(host)} == {3, 4}


def test_bus_off_sends_a_bus_off_error_frame_then_fails_every_bus_on_the_wire(wire):
    clock, emu, host, _ = wire
    drain(host)
    emu.bus_off()
    frames = drain(host)
    assert frames == [("error", CAN_ERR_BUSOFF, None)]
    with pytest.raises(can.CanOperationError, match="bus-off"):
        send(host, 3, Cmd.SET_INPUT_VEL, {"Input_Vel": 0.0, "Input_Torque_FF": 0.0})
    clock.advance(0.2)
    emu.poll()
    assert drain(host) == []
    emu.clear_faults()
    send(host, 3, Cmd.SET_INPUT_VEL, {"Input_Vel": 0.0, "Input_Torque_FF": 0.0})
    clock.advance(0.2)
    emu.poll()
    assert heartbeats(drain(host), 3)


def test_error_frames_reach_the_host(wire):
    _, emu, host, _ = wire
    drain(host)
    emu.send_error_frames(3)
    assert [f[0] for f in drain(host)] == ["error"] * 3
    with pytest.raises(ValueError, match="count"):
        emu.send_error_frames(0)


def test_a_persistent_over_current_comes_back_after_clear_errors(wire):
    clock, emu, host, _ = wire
    arm(host, 4)
    emu.poll()
    emu.inject_axis_error(4, OVER_CURRENT, persistent=True)
    arm(host, 4)
    emu.poll()
    assert emu.axis(4).axis_error == OVER_CURRENT and not emu.axis(4).closed_loop
    emu.clear_faults()
    arm(host, 4)
    emu.poll()
    assert emu.axis(4).closed_loop


def test_garbage_from_the_host_is_counted_not_fatal(wire):
    clock, emu, host, _ = wire
    host.send(can.Message(arbitration_id=(3 << 5) | Cmd.SET_INPUT_VEL, data=b"\x00\x01", is_extended_id=False))
    host.send(can.Message(arbitration_id=(3 << 5) | 0x1E, data=b"", is_extended_id=False))
    host.send(can.Message(arbitration_id=0x1234567, data=b"", is_extended_id=True))
    nan = bytes.fromhex("0000c07f") + bytes(4)
    host.send(can.Message(arbitration_id=(3 << 5) | Cmd.SET_INPUT_VEL, data=nan, is_extended_id=False))
    emu.poll()
    assert dict(emu.dropped) == {"dlc": 1, "unknown": 1, "extended": 1, "nonfinite": 1}
    assert emu.axis(3).input_vel == 0.0


def test_first_order_plant_integrates_exactly():
    clock = ManualClock()
    plant = KinematicWheelPlant(clock, [0], time_constant=0.1)
    plant.command(0, 1.0)
    for _ in range(7):
        clock.advance(0.05)
        plant.measure(0)
    pos, vel = plant.measure(0)
    t = 0.35
    assert vel == pytest.approx(1.0 - math.exp(-t / 0.1), abs=1e-12)
    assert pos == pytest.approx(t - 0.1 * (1.0 - math.exp(-t / 0.1)), abs=1e-12)
    with pytest.raises(KeyError, match="no wheel for node 5"):
        plant.measure(5)
    with pytest.raises(ValueError, match="time_constant"):
        KinematicWheelPlant(clock, [0], time_constant=-1.0)
