"""The harness's lockstep plumbing: nothing holds sim time for nobody, nothing waits for a world that stopped.

Three wall-clock stalls these pin down (each made the hil conformance suite
crawl, 127 s for 43 checks, 20 s of CPU):

* a frame held for a driver camera that is not open: never delivered, so
  every frame cost the hand-over's LOST_AFTER of wall time;
* a paused or unplugged emulator stopped reading its source, and the sim
  camera, paced to that source, held sim time until the sim clock dropped
  the hold after five wall seconds;
* a serial tick deferred (waiting for a step to ask) kept closing a device
  waiting for DEFER_TICK.
"""

from __future__ import annotations

import threading
import time
import types

import numpy as np

from fetchd.clock import ManualClock, MonotonicClock
from fetchd.drivers.types import Intrinsics, RGBDFrame
from fetchd.hil.odrive_lockstep import WireLockstepClock
from fetchd.hil.realsense_emulator import RealSenseEmulator
from fetchd.hil.realsense_source import SyntheticSource
from fetchd.hil.sim_source import FrameHandover, SimFrameSource
from fetchd.hil.sim_wire import DEFER_TICK, SimWireSync


class _HoldClock(ManualClock):
    """A manual clock that records the capture holds set on it, as the sim clock keeps them."""

    def __init__(self) -> None:
        super().__init__(10.0)
        self.holds: list[float] = []

    def add_hold(self, t: float) -> None:
        self.holds.append(t)

    def release_hold(self, t: float) -> None:
        self.holds.remove(t)


class _SimCamera:
    """What SimFrameSource uses of the sim camera: a frame per read, and whether it is paced."""

    def __init__(self, clock) -> None:
        self.clock = clock
        self.sim = types.SimpleNamespace(params=types.SimpleNamespace(camera_rate_hz=5.0))
        self.intrinsics = Intrinsics.from_fov(32, 24, 60.0)
        self.paced: list[bool] = []
        self.reads = 0

    def pace_to_reader(self, enable: bool) -> bool:
        self.paced.append(enable)
        return True

    def read(self, timeout: float) -> RGBDFrame:
        self.reads += 1
        self.clock.advance(0.2)
        return RGBDFrame(np.zeros((24, 32, 3), np.uint8), np.ones((24, 32), np.float32), self.intrinsics,
                         np.eye(4), self.clock.now(), self.reads)


def test_without_a_driver_camera_the_source_reads_nothing_and_holds_nothing():
    clock = _HoldClock()
    camera = _SimCamera(clock)
    source = SimFrameSource(camera, FrameHandover(clock))
    assert source.next_frame(0.01) is None
    assert camera.reads == 0 and clock.holds == [] and True not in camera.paced


def test_with_a_driver_camera_each_frame_is_held_until_delivered_and_idle_lets_go():
    clock = _HoldClock()
    camera = _SimCamera(clock)
    handover = FrameHandover(clock)
    source = SimFrameSource(camera, handover)
    handover.attach()
    frame = source.next_frame(1.0)
    assert frame is not None and camera.paced == [True]
    assert clock.holds == [frame.stamp], "sim time is held at the frame's capture"
    handover.delivered()                                  # nobody pacing: delivery ends the hold
    assert clock.holds == []
    assert source.next_frame(1.0) is not None and len(clock.holds) == 1
    source.idle()                                         # the emulator stops reading
    assert clock.holds == [] and camera.paced == [True, False]
    handover.detach()
    assert source.next_frame(0.01) is None and camera.reads == 2


class _IdleCountingSource(SyntheticSource):
    def __init__(self, *args, **kwargs) -> None:
        super().__init__(*args, **kwargs)
        self.idled = threading.Event()

    def idle(self) -> None:
        self.idled.set()


def test_a_paused_emulator_tells_its_source_it_stopped_reading():
    source = _IdleCountingSource(MonotonicClock(), 64, 48, 30)
    emulator = RealSenseEmulator(source)
    try:
        assert not source.idled.wait(0.2), "a streaming emulator is reading"
        emulator.pause()
        assert source.idled.wait(2.0)
    finally:
        emulator.close()


def test_a_deferred_serial_tick_gives_up_as_soon_as_its_bus_shuts_down():
    sync = SimWireSync(WireLockstepClock(0.0, 0.005), 100.0)
    bus = types.SimpleNamespace(running=True, is_open=True)
    sync.attach_serial(bus, threading.RLock())
    entered = threading.Event()

    def tick() -> None:
        with sync.tick_guard():
            entered.set()

    worker = threading.Thread(target=tick)
    t0 = time.monotonic()
    worker.start()
    assert not entered.wait(0.1), "nobody stepping asked for the tick: it waits"
    bus.running = False
    worker.join(timeout=DEFER_TICK)
    assert entered.is_set() and time.monotonic() - t0 < DEFER_TICK / 2


def test_one_step_request_lets_one_tick_through():
    sync = SimWireSync(WireLockstepClock(0.0, 0.005), 100.0)
    bus = types.SimpleNamespace(running=True, is_open=True)
    sync.attach_serial(bus, threading.RLock())
    sync._requested.set()                  # what pre_step does before it wakes the bus
    with sync.tick_guard():
        pass
    assert not sync._requested.is_set(), "the request is used up by the tick it let through"
