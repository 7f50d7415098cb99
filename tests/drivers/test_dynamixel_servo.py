"""A servo's stop: held where it can come to rest, never behind it (``ServoState.hold``).

The conformance check ``stop_from_another_thread_holds_the_arm`` failed over
the hil wires: the stop set goal = the newest reading, which is up to a tick
old and short of the braking distance, so the servo braked, reversed and
drove back, still moving when the check looked.
"""

from __future__ import annotations

import pytest

from fetchd.clock import ManualClock
from fetchd.drivers.dynamixel import control_table as ct
from fetchd.drivers.dynamixel.servo import Reading, ServoSpec, ServoState
from fetchd.hil.dynamixel_plant import KinematicJointPlant

ACCEL = 10.0          # rad/s^2, the servo's Profile Acceleration
SPEED = 2.0           # rad/s, its Profile Velocity


def servo(position: float, velocity: float, stamp: float, goal: float | None = None,
          deadline: float | None = None) -> ServoState:
    spec = ServoSpec(1, "waist", "arm", ct.velocity_units(SPEED), ct.acceleration_units(ACCEL))
    ticks = ct.rad_to_ticks(position)
    st = ServoState(spec, ticks, Reading(position, velocity, 0.0, velocity != 0.0, stamp), ticks)
    if goal is not None:
        st.aim(ct.rad_to_ticks(goal), deadline)
    return st


def test_a_servo_at_rest_holds_where_it_is():
    st = servo(0.3, 0.0, stamp=1.0, goal=1.5, deadline=9.0)
    st.hold(now=1.01)
    assert st.goal_ticks == ct.rad_to_ticks(0.3) and st.deadline is None


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_moving_servo_holds_at_its_braking_point_ahead_of_the_reading(sign):
    v, age = sign * 1.5, 0.01
    st = servo(0.0, v, stamp=2.0, goal=sign * 2.5, deadline=9.0)
    st.hold(now=2.0 + age)
    accel = ct.acceleration_units(ACCEL) * ct.RAD_S2_PER_ACC_UNIT
    expected = v * age + v * abs(v) / (2 * accel)
    assert ct.ticks_to_rad(st.goal_ticks) == pytest.approx(expected, abs=2 * ct.RAD_PER_TICK)
    assert ct.ticks_to_rad(st.goal_ticks) * sign > 0.1, "ahead of the reading, never behind it"


def test_the_hold_never_passes_the_goal_it_was_heading_for():
    st = servo(1.0, 1.5, stamp=0.0, goal=1.02, deadline=5.0)
    st.hold(now=0.0)
    assert st.goal_ticks == ct.rad_to_ticks(1.02)


def test_a_stopped_joint_comes_to_rest_without_swinging_back():
    clock = ManualClock(0.0)
    # the plant brakes at the rate the register can express, as the servo does
    accel = ct.acceleration_units(ACCEL) * ct.RAD_S2_PER_ACC_UNIT
    plant = KinematicJointPlant(clock, {1: 0.0}, max_speed=SPEED, max_accel=accel, step=0.001)
    plant.command(1, 2.5, SPEED, accel, True)
    clock.advance(0.4)                             # accelerated to ~2 rad/s, well short of the goal
    read_at = clock.now()
    pos, vel, _ = plant.measure(1)
    assert vel > 1.5
    st = servo(pos, vel, stamp=read_at, goal=2.5, deadline=10.0)
    st.present_ticks = ct.rad_to_ticks(pos)
    clock.advance(0.01)                            # the stop lands a tick after the reading
    st.hold(now=clock.now())
    plant.command(1, ct.ticks_to_rad(st.goal_ticks), SPEED, accel, True)
    path = []
    for _ in range(100):
        clock.advance(0.005)
        path.append(plant.measure(1)[0])
    steps = [b - a for a, b in zip(path, path[1:])]
    assert min(steps) > -1e-6, "the joint reversed after the stop"
    assert abs(path[-1] - ct.ticks_to_rad(st.goal_ticks)) < 1e-6 and abs(steps[-1]) < 1e-9
