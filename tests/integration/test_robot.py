"""The Robot (safety + loop + drivers) on the fake drivers with a manual clock.

These run the whole tick path a real daemon runs, in lockstep, so the safety
rules are checked where they matter: on what reaches the base.
"""

import math

import pytest

from fetchd import config as config_mod
from fetchd.clock import ManualClock
from fetchd.control.robot import Robot
from fetchd.drivers.registry import DriverSet
from fetchd.errors import CommandRejected


def make_robot(**overrides):
    cfg = config_mod.load(overrides={"drivers": {"default": "fake"}, **overrides})
    clock, wall = ManualClock(), ManualClock()
    drivers = DriverSet(cfg, clock)
    drivers.open()
    robot = Robot(cfg, drivers, clock=clock, wall_clock=wall)
    robot.loop.step()  # first tick: the robot now accepts commands
    return robot, clock, wall


def run_until(robot, clock, t):
    while clock.now() < t - 1e-9:
        robot.loop.step()


def test_command_timeout_boundary_on_the_base():
    robot, clock, _ = make_robot(limits={"max_linear_accel": 20.0})
    t0 = clock.now()
    robot.drive(0.3, 0.0, None)  # default duration = command timeout 0.5 s
    run_until(robot, clock, t0 + 0.4)
    assert robot.drivers["base"].odometry().linear == pytest.approx(0.3)
    assert robot.state == "moving"
    run_until(robot, clock, t0 + 0.6)
    odom = robot.drivers["base"].odometry()
    assert odom.linear == 0.0
    x_stop = odom.pose.x
    run_until(robot, clock, t0 + 1.0)
    assert robot.drivers["base"].odometry().pose.x == pytest.approx(x_stop)
    assert robot.state == "idle"
    assert 0.12 < x_stop < 0.16  # ~0.5 s at 0.3 m/s, after the ramp


@pytest.mark.parametrize("linear,angular", [(math.nan, 0.0), (0.0, math.inf)])
def test_non_finite_commands_rejected_and_nothing_moves(linear, angular):
    robot, clock, _ = make_robot()
    with pytest.raises(CommandRejected, match="not finite"):
        robot.drive(linear, angular, 0.3)
    run_until(robot, clock, clock.now() + 0.5)
    odom = robot.drivers["base"].odometry()
    assert (odom.pose.x, odom.pose.y, odom.pose.theta) == (0.0, 0.0, 0.0)


def test_estop_latch_through_the_robot():
    robot, clock, _ = make_robot()
    events = []
    robot.events.subscribe(events.append)
    robot.drive(0.2, 0.0, 0.5)
    run_until(robot, clock, clock.now() + 0.1)
    robot.estop("operator pressed the button")
    robot.loop.step()
    assert robot.drivers["base"].odometry().linear == 0.0
    assert robot.state == "estop"
    with pytest.raises(CommandRejected, match="e-stop is latched"):
        robot.drive(0.2, 0.0, 0.5)
    robot.reset_estop()
    robot.loop.step()
    assert robot.state == "idle"
    robot.drive(0.2, 0.0, 0.5)
    kinds = [e["kind"] for e in events]
    assert "estop" in kinds and {"state": "estop"}.items() <= next(
        e for e in events if e["kind"] == "state" and e["state"] == "estop").items()


def test_stall_watchdog_stops_every_driver_and_latches():
    robot, clock, wall = make_robot()
    robot.drive(0.2, 0.0, 0.5)
    robot.loop.step()
    base = robot.drivers["base"]
    assert base.odometry().linear > 0
    wall.advance(0.25)            # the loop has not ticked for 250 ms of wall time
    assert robot.watchdog.check() is True
    clock.advance(0.1)
    assert base.odometry().linear == 0.0  # stopped by the watchdog, not the loop
    assert robot.state == "fault"
    with pytest.raises(CommandRejected, match="stalled"):
        robot.drive(0.2, 0.0, 0.5)


def test_device_fault_stops_robot_and_blocks_reset():
    robot, clock, _ = make_robot(fake={"faults_enabled": True, "base_fault": "garbage",
                                       "fault_after": 0.2})
    robot.drive(0.2, 0.0, 0.5)
    run_until(robot, clock, clock.now() + 0.5)
    assert robot.state == "fault"
    status = robot.status()
    assert status["fault"].startswith("base")
    assert status["velocity"] == {"linear": 0.0, "angular": 0.0}
    with pytest.raises(CommandRejected, match="cannot reset"):
        robot.reset_estop()


def test_status_shape():
    robot, clock, _ = make_robot()
    s = robot.status()
    assert s["state"] == "idle"
    assert set(s["health"]) == {"camera", "base", "head", "arm"}
    assert all(h["state"] == "ok" for h in s["health"].values())
    assert set(s["pose"]) == {"x", "y", "theta"}
    assert {"rate_hz", "p50_ms", "p99_ms", "overruns"} <= set(s["loop"])
    assert s["loop"]["rate_hz"] == 50.0


def test_head_and_arm_commands_reach_the_devices_and_respect_limits():
    robot, clock, _ = make_robot()
    robot.move_head(0.5, -0.4, 2.0)
    robot.move_arm({"shoulder": 0.3, "elbow": -0.2}, 3.0)
    robot.set_gripper(0.05, 2.0)
    run_until(robot, clock, clock.now() + 2.0)
    head = robot.drivers["head"].state()
    assert (head.pan, head.tilt) == (pytest.approx(0.5, abs=1e-3), pytest.approx(-0.4, abs=1e-3))
    joints = robot.drivers["arm"].joint_state().as_dict()
    assert joints["shoulder"] == pytest.approx(0.3, abs=1e-3)
    assert joints["elbow"] == pytest.approx(-0.2, abs=1e-3)
    assert robot.drivers["arm"].gripper().aperture == pytest.approx(0.05, abs=1e-3)
    with pytest.raises(CommandRejected, match=r"head: pan = 3 is out of range: allowed \[-1.571, 1.571\]"):
        robot.move_head(3.0, 0.0)
    with pytest.raises(CommandRejected, match="unknown joint 'knee'"):
        robot.move_arm({"knee": 0.1})
    with pytest.raises(CommandRejected, match="gripper: aperture = 0.2 is out of range"):
        robot.set_gripper(0.2)
    with pytest.raises(CommandRejected, match="not a finite number"):
        robot.move_arm({"waist": math.nan})


def test_joint_command_lapses_and_estop_freezes_the_head():
    robot, clock, _ = make_robot()
    robot.move_head(1.5, 0.0, 0.1)      # far target, tiny time allowance: the move lapses
    run_until(robot, clock, clock.now() + 1.0)
    pan_after_lapse = robot.drivers["head"].state().pan
    assert 0.0 < pan_after_lapse < 1.0
    robot.move_head(-1.5, 0.0, 5.0)
    robot.loop.step()
    robot.estop("test")
    pan_at_estop = robot.drivers["head"].state().pan
    run_until(robot, clock, clock.now() + 1.0)
    assert robot.drivers["head"].state().pan == pytest.approx(pan_at_estop, abs=1e-6)
    with pytest.raises(CommandRejected, match="e-stop is latched"):
        robot.move_head(0.0, 0.0)


def test_a_dead_loop_refuses_commands_and_reset():
    robot, clock, _ = make_robot()
    robot.loop.error = RuntimeError("tick raised")
    with pytest.raises(CommandRejected, match="control loop is not running"):
        robot.drive(0.1, 0.0, 0.2)
    with pytest.raises(CommandRejected, match="cannot reset"):
        robot.reset_estop()


def test_stop_and_estop_run_the_stop_hooks():
    robot, clock, _ = make_robot()
    calls = []
    robot.stop_hooks.append(lambda: calls.append("hook"))
    robot.stop_base()
    assert calls == []           # the navigator's own stop does not cancel itself
    robot.stop()
    robot.estop("test")
    assert calls == ["hook", "hook"]
