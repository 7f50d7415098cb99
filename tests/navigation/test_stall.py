"""The stall watch: driving commanded for stall_time without moving is reported once, then re-armed."""

import math

from fetchd.drivers.types import Pose2D
from fetchd.navigation.params import navigation_config
from fetchd.navigation.stall import StallWatch

CFG = navigation_config(stall_time=4.0, stall_distance=0.05, stall_angle_deg=5.0)
HERE = Pose2D(1.0, 2.0, 0.3)


def feed(watch, poses, linear=0.2, angular=0.0, dt=0.2):
    return [watch.commanded(k * dt, linear, angular, p) for k, p in enumerate(poses)]


def test_a_wedged_robot_stalls_once_after_stall_time():
    fired = feed(StallWatch(CFG), [HERE] * 30)
    assert fired.index(True) == 20 and fired.count(True) == 1   # 4.0 s at 0.2 s a command


def test_a_robot_that_moves_or_turns_never_stalls():
    driving = [Pose2D(HERE.x + 0.02 * k, HERE.y, HERE.theta) for k in range(60)]
    turning = [Pose2D(HERE.x, HERE.y, HERE.theta + math.radians(2.0) * k) for k in range(60)]
    assert not any(feed(StallWatch(CFG), driving))
    assert not any(feed(StallWatch(CFG), turning, linear=0.0, angular=0.5))


def test_creeping_slower_than_stall_distance_per_stall_time_is_a_stall():
    creeping = [Pose2D(HERE.x + 0.001 * k, HERE.y, HERE.theta) for k in range(30)]
    assert any(feed(StallWatch(CFG), creeping))


def test_a_stop_rearms_the_watch_and_zero_stall_time_turns_it_off():
    watch = StallWatch(CFG)
    feed(watch, [HERE] * 15)
    assert not watch.commanded(3.0, 0.0, 0.0, HERE)              # a stop: not motion
    assert not any(watch.commanded(3.2 + 0.2 * k, 0.2, 0.0, HERE) for k in range(19))
    off = StallWatch(navigation_config(stall_time=0.0))
    assert not any(feed(off, [HERE] * 100))


def test_a_wheel_slip_seen_by_the_localiser_backs_the_robot_away_once_per_slip(tmp_path):
    """The stall watch cannot see a wedged base whose odometry runs on; the localiser can (its scan
    stays put). A slip it reports makes the navigator back up and replan, as after a stall."""
    from types import SimpleNamespace

    from fetchd.navigation.localising import Localised
    from fetchd.navigation.mapped import BACKUP_SPEED
    from fetchd.testing.synthetic import Scene

    from nav_helpers import frame, stub_navigator

    nav, robot, seen = stub_navigator(tmp_path, grid_size=160)
    nav.poses = SimpleNamespace(odom_at=lambda stamp: robot.odometry.pose)
    real = nav.localisation.localise
    slips = iter([False, True, False, False])

    def localise(fr, odom):
        out = real(fr, odom)
        return Localised(out.pose, out.rays, out.rebuilt, next(slips))

    nav.localisation.localise = localise
    nav.goto(1.5, 0.0)
    fr = frame(Scene([]), robot.pose)
    nav.cycle(fr)
    assert robot.drives and robot.drives[-1][0] != BACKUP_SPEED      # driving to the goal
    nav.cycle(fr)                                                      # the slip
    assert robot.drives[-1] == (BACKUP_SPEED, 0.0)
    notes = [e.get("note", "") for e in seen if e["kind"] == "navigation"]
    assert sum("wheel slip" in n for n in notes) == 1
    assert nav._job.reactive_stops == 1 and nav._job.phase == "plan"
    nav.cycle(fr)                                                      # still backing up, no second stall
    assert robot.drives[-1] == (BACKUP_SPEED, 0.0) and nav._job.reactive_stops == 1


def test_a_recovery_does_not_back_into_an_obstacle_the_map_shows_behind(tmp_path):
    """The camera looks ahead: what is behind the robot is known only from the map (a chair leg
    passed on the way in). With one there, a stall's recovery replans from where the robot stands;
    over unknown floor it backs up as always (the backup breaks the stop-replan-stop loop)."""
    from fetchd.navigation.job import Job
    from fetchd.navigation.mapped import BACKUP_SPEED

    from nav_helpers import stub_navigator

    nav, robot, _ = stub_navigator(tmp_path, grid_size=160)
    here = Pose2D(0.0, 0.0, 0.0)
    job = Job("goto", "mapped", goal=(1.5, 0.0), phase="follow")
    nav._stalled(job, 10.0)
    cmd = nav._backing(job, here, 10.0)
    assert cmd is not None and cmd.linear == BACKUP_SPEED and job.recover_until > 10.0
    r, c = nav.grid.world_to_cell(-0.23, 0.0)
    nav.grid.log_odds[r, c] = 3.0
    assert nav._backing(job, here, 10.0) is None and job.recover_until == 10.0
    assert "obstacle just behind" in job.history[-1]
