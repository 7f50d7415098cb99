"""The lockstep sim clock: sleeping steps physics; the camera renders off the pacing thread at exact times."""

from __future__ import annotations

import math
import threading

import pytest

from fetchd.clock import Clock
from fetchd.sim_driver.camera import SimCamera

from .helpers import lab, make_sim


@pytest.fixture
def sim():
    s = make_sim(lab())
    yield s
    s.close()


def test_sleep_until_steps_physics_to_the_first_step_at_or_after_t(sim):
    clock = sim.clock
    assert isinstance(clock, Clock) and clock.realtime is False
    assert clock.now() == 0.0
    clock.sleep_until(0.02)
    assert clock.steps == math.ceil(0.02 * 240) == 5
    assert clock.now() == pytest.approx(5 / 240)
    clock.sleep_until(0.01)                      # the past: returns at once, time does not move
    assert clock.steps == 5
    clock.advance(1.0)
    assert clock.steps == 5 + 240


def test_time_only_moves_when_someone_waits(sim):
    pose = sim.robot_pose2d()
    assert sim.clock.now() == 0.0 and sim.robot_pose2d() == pose


def test_control_loop_runs_in_lockstep_without_overruns(sim):
    from fetchd.control.loop import ControlLoop
    ticks = []
    loop = ControlLoop(sim.clock, 50.0, ticks.append)
    for _ in range(100):
        loop.step()
    assert len(ticks) == 100 and loop.stats.overruns == 0
    periods = [b - a for a, b in zip(ticks, ticks[1:])]
    assert all(abs(p - 0.02) <= sim.clock.dt + 1e-9 for p in periods)
    assert ticks[-1] == pytest.approx(99 * 0.02, abs=sim.clock.dt)


def test_camera_frames_render_at_exact_times_while_another_thread_paces(sim):
    """The reader blocks on the clock; the pacer's stepping pauses at each capture time."""
    camera = SimCamera(sim, sim.clock)
    camera.open()
    stamps, errors = [], []

    def reader():
        try:
            for _ in range(5):
                stamps.append(camera.read(2.0).stamp)
        except Exception as exc:  # surfaced by the assertion below
            errors.append(exc)

    sim.clock.sleep_until(0.0)                    # this thread is the pacer from now on
    worker = threading.Thread(target=reader)
    worker.start()
    while worker.is_alive() and sim.clock.now() < 3.0:
        sim.clock.sleep_until(sim.clock.now() + 0.02)
    worker.join(timeout=30.0)
    assert not errors, errors
    expected = [math.ceil(k * 0.2 * 240 - 1e-6) / 240 for k in range(5)]
    assert stamps == pytest.approx(expected, abs=1e-9)
    assert sim.clock.now() < 0.85, "the pacer stepped on while the reader was done"


def test_camera_read_steps_the_clock_itself_when_nobody_paces(sim):
    camera = SimCamera(sim, sim.clock)
    camera.open()
    frames = [camera.read(1.0) for _ in range(3)]
    assert [f.stamp for f in frames] == pytest.approx([0.0, 0.2, 0.2 + 0.2], abs=sim.clock.dt)
    assert sim.clock.now() == pytest.approx(frames[-1].stamp)
    assert camera.frames_rendered == 3


def test_a_closed_simulation_still_lets_time_pass_but_not_physics():
    s = make_sim(lab())
    clock = s.clock
    s.close()
    clock.sleep_until(1.0)
    assert clock.now() >= 1.0
    assert clock.wait_until(2.0) is False


def test_pace_to_reader_holds_time_for_a_slow_reader(sim):
    """With pacing on, sim time waits at each frame time for the reader: no frame is skipped."""
    import numpy as np
    camera = SimCamera(sim, sim.clock)
    camera.open()
    assert camera.pace_to_reader(True) is True
    got, errors = [], []

    def slow_reader():
        rng = np.random.default_rng(0)
        try:
            for _ in range(8):
                frame = camera.read(2.0)
                got.append((frame.stamp, sim.clock.now()))
                np.linalg.svd(rng.standard_normal((200, 200)))   # perception's work, in wall time
        except Exception as exc:  # surfaced by the assertion below
            errors.append(exc)
        finally:
            camera.pace_to_reader(False)

    sim.clock.sleep_until(0.0)
    worker = threading.Thread(target=slow_reader)
    worker.start()
    while worker.is_alive() and sim.clock.now() < 5.0:
        sim.clock.sleep_until(sim.clock.now() + 0.02)
    worker.join(timeout=30.0)
    assert not errors, errors
    stamps = [s for s, _ in got]
    assert stamps == pytest.approx([math.ceil(k * 0.2 * 240 - 1e-6) / 240 for k in range(8)], abs=1e-9)
    assert all(now - stamp < 0.2 + 2 * sim.clock.dt for stamp, now in got[:-1])


def _clock():
    from fetchd.sim_driver.sim_clock import SimClock
    return SimClock(240.0, threading.RLock(), lambda: None)


def test_a_hold_whose_thread_has_ended_is_dropped_at_once():
    """A reader that died holding a capture time must not wedge the loop (for the long safety
    net's 120 s): stepping past it goes on at once."""
    clock = _clock()
    reader = threading.Thread(target=clock.add_hold, args=(0.05,), name="dead-reader")
    reader.start()
    reader.join()
    assert clock.holds() == [0.05]
    clock.advance(0.1)
    assert clock.now() >= 0.1 - 1e-9 and clock.holds() == []


def test_a_live_readers_hold_stops_time_until_it_lets_go():
    """However long a loaded machine keeps a live reader on its frame, sim time waits for it
    (a flat 5 s timeout let holds lapse under load and the sim ran on unseen)."""
    clock = _clock()
    done, holding = threading.Event(), threading.Event()

    def reader():
        clock.add_hold(0.05)
        holding.set()
        done.wait()
        clock.release_hold(0.05)

    r = threading.Thread(target=reader, name="busy-reader")
    r.start()
    holding.wait()
    pacer = threading.Thread(target=clock.advance, args=(0.1,))
    pacer.start()
    pacer.join(timeout=0.5)
    assert pacer.is_alive() and clock.now() == pytest.approx(12 / 240)   # stopped at the hold
    done.set()
    r.join()
    pacer.join(timeout=10.0)
    assert not pacer.is_alive() and clock.now() >= 0.1 - 1e-9
