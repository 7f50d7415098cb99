"""A long lockstep episode: the real ControlLoop paces the sim while a reader thread takes frames.

The loop is stepped on the test's thread (no wall-clock waiting anywhere); the
camera is read on another, as perception reads it in the daemon.

Marked slow: a minute of sim time with the camera at 5 Hz in a random home.
"""

from __future__ import annotations

import math
import threading

import pytest

from fetchd.control.loop import ControlLoop
from fetchd.errors import DriverError
from fetchd.sim_driver.truth import relative_pose

from .helpers import provider

pytestmark = pytest.mark.slow


def test_a_minute_of_driving_with_the_camera_in_lockstep():
    p = provider(world="random", seed=11)
    clock = p.clock()
    base, camera = p.create("base", clock), p.create("camera", clock)
    base.open()
    camera.open()
    truth = p.truth
    start = truth.robot_pose()
    stamps, errors, done = [], [], threading.Event()

    def tick(now: float) -> None:          # back and forth while turning: stays within ~0.3 m of start
        base.set_velocity(0.2 * math.sin(2 * math.pi * now / 8.0), 0.4, now + 0.5)

    def reader() -> None:
        while not done.is_set():
            try:
                stamps.append(camera.read(2.0).stamp)
            except DriverError as exc:
                if not done.is_set():
                    errors.append(exc)
                return

    loop = ControlLoop(clock, 50.0, tick)
    worker = threading.Thread(target=reader)
    worker.start()
    try:
        while clock.now() < 60.0:
            loop.step()                      # this thread paces: each step's sleep steps physics
    finally:
        done.set()
        clock.release_pacer()                # the reader finishes its last frame by itself
        worker.join(timeout=30.0)
    assert not worker.is_alive() and not errors, errors
    assert loop.stats.overruns == 0
    gaps = [b - a for a, b in zip(stamps, stamps[1:])]
    assert len(stamps) >= 5 * 59 and all(g == pytest.approx(0.2, abs=clock.dt + 1e-9) for g in gaps)
    odo = base.odometry().pose
    moved = relative_pose(start, truth.robot_pose())
    travelled = 0.2 * 2 / math.pi * 60          # the integral of |v|
    assert math.hypot(odo.x - moved[0], odo.y - moved[1]) < 0.03 * travelled
    assert abs(math.remainder(odo.theta - moved[2], 2 * math.pi)) < math.radians(3.0)
    base.close()
    camera.close()
    p.close()
