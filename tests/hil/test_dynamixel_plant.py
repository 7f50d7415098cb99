"""The kinematic plant behind emulated servos: profile-limited motion on an injected clock."""

from __future__ import annotations

import math

import pytest

from fetchd.clock import ManualClock
from fetchd.hil.dynamixel_plant import KinematicJointPlant


def test_a_move_follows_the_trapezoid_and_respects_both_limits():
    clock = ManualClock(5.0)
    plant = KinematicJointPlant(clock, {1: 0.0})
    plant.command(1, 1.0, 2.0, 10.0, True)
    peak_v, prev_v = 0.0, 0.0
    for _ in range(100):                 # 1 s in 10 ms samples
        clock.advance(0.01)
        pos, vel, _ = plant.measure(1)
        assert abs(vel - prev_v) <= 10.0 * 0.01 + 1e-9
        peak_v = max(peak_v, vel)
        prev_v = vel
    assert peak_v == pytest.approx(2.0, abs=1e-6)
    # 1 rad at 2 rad/s with 0.2 s ramps at either end: there at 0.7 s, at rest afterwards
    assert plant.measure(1)[:2] == (1.0, 0.0)


def test_time_to_goal_matches_the_profile():
    clock = ManualClock()
    plant = KinematicJointPlant(clock, {1: 0.0})
    plant.command(1, 1.0, 2.0, 10.0, True)
    clock.advance(0.69)
    assert plant.measure(1)[0] < 1.0 - 1e-4
    clock.advance(0.02)
    assert plant.measure(1)[0] == pytest.approx(1.0, abs=1e-4)


def test_a_goal_changed_in_flight_overshoots_then_returns():
    clock = ManualClock()
    plant = KinematicJointPlant(clock, {1: 0.0})
    plant.command(1, 2.0, 2.0, 10.0, True)
    clock.advance(0.5)
    here = plant.measure(1)[0]
    plant.command(1, here, 2.0, 10.0, True)          # "hold": goal = present while moving at 2 rad/s
    clock.advance(0.2)
    assert plant.measure(1)[0] == pytest.approx(here + 0.2, abs=0.01)   # braked over v^2 / 2a
    clock.advance(1.0)
    assert plant.measure(1)[:2] == (here, 0.0)


def test_torque_off_holds_still_and_zero_profile_means_the_plants_top_speed():
    clock = ManualClock()
    plant = KinematicJointPlant(clock, {1: 0.3, 2: 0.0}, max_speed=4.0)
    plant.command(1, 1.0, 1.0, 10.0, False)
    plant.command(2, 10.0, 0.0, 0.0, True)
    clock.advance(1.0)
    assert plant.measure(1) == (0.3, 0.0, 0.0)
    assert plant.measure(2)[1] == pytest.approx(4.0)


def test_load_shows_in_the_current_and_unknown_ids_are_named():
    clock = ManualClock()
    plant = KinematicJointPlant(clock, {6: 0.0})
    plant.set_load(6, -0.4)
    assert plant.measure(6)[2] == pytest.approx(-0.4)
    with pytest.raises(KeyError, match="no joint for servo id 9; it has 6"):
        plant.measure(9)
    with pytest.raises(ValueError, match="at least one joint"):
        KinematicJointPlant(clock, {})
    with pytest.raises(ValueError, match="max_speed"):
        KinematicJointPlant(clock, {1: 0.0}, max_speed=math.nan)
