"""The RealSense emulator's frames from the sim camera, and the hand-over that holds sim time per frame.

Why a hand-over: the simulated camera can freeze sim time while its reader
works on a frame (``pace_to_reader``), so whatever perception does takes no
sim time and a lockstep run repeats. Across the emulated wire the reader is
two threads further away: the emulator injects the frame into librealsense,
the driver's thread aligns and queues it, perception reads it. So the sim
camera's hold is carried across the wire by a :class:`FrameHandover`:

* the source holds sim time at each frame's capture (:meth:`FrameHandover.hold`)
  before it hands the frame to the emulator;
* the driver's camera (:class:`~.lockstep_camera.LockstepRealSenseCamera`)
  reports the frame *delivered* to its queue -- with nobody pacing, the hold
  ends there, so the driver stamps it on arrival at its true capture time --
  and, with perception pacing, *taken* by a read; the reader's next read
  ends the hold, as the sim camera's own does;
* a hold whose frame never arrives (librealsense dropped an incomplete set)
  is let go after :data:`LOST_AFTER` wall seconds, one whose reader is busy
  after :data:`BUSY_AFTER`, so a lost frame costs a pause, never a wedge.

At most one frame is in flight: while it is held, sim time cannot reach the
next capture.

Time is held only for a frame somebody will receive. With no driver camera
open (:meth:`FrameHandover.attach`) -- a run that uses only the base or the
arm, the moments before the daemon opens its camera -- nobody streams, so no
frame is ever delivered and every held frame cost :data:`LOST_AFTER` of wall
time (a conformance test of the arm crawled at a fifth of real time). And
while the emulator stops reading its source (a camera-stop or unplug fault)
the sim camera, paced to this source, held sim time at its last delivery
until the sim clock dropped the hold after five wall seconds, freezing the
whole daemon. So the source reads nothing without a receiver, and lets go of
every hold -- its own and the sim camera's pacing -- whenever it is not
being read (:meth:`SimFrameSource.idle`).
"""

from __future__ import annotations

import collections
import math
import threading
import time

from ..drivers.types import Intrinsics
from ..errors import DriverError, DriverTimeout
from ..sim_driver.camera import SimCamera
from .realsense_source import SourceFrame

#: wall seconds a held frame may take to reach the driver's queue before the hold is dropped
LOST_AFTER = 1.0
#: wall seconds a pacing reader may keep a frame before sim time goes on without it
BUSY_AFTER = 10.0


class FrameHandover:
    """The sim-time hold of the one frame between capture and its reader (see the module doc)."""

    def __init__(self, clock) -> None:
        self.clock = clock
        self._cond = threading.Condition()
        self._held: float | None = None
        self._state = "free"            # free | in_flight | queued | taken
        self._since = 0.0
        self._receivers = 0
        self.paced = False
        self.dropped_holds = 0

    def attach(self) -> None:
        """A driver camera is streaming from the emulator: its frames are worth holding time for."""
        with self._cond:
            self._receivers += 1
            self._cond.notify_all()

    def detach(self) -> None:
        """A driver camera stopped streaming (closed); with none left, nothing is held."""
        with self._cond:
            self._receivers = max(0, self._receivers - 1)
            if not self._receivers:
                self._release_locked()

    def wait_receiver(self, timeout: float) -> bool:
        """True once a driver camera is attached; False after ``timeout`` wall seconds without one."""
        with self._cond:
            return self._cond.wait_for(lambda: self._receivers > 0, timeout)

    def hold(self, t: float) -> None:
        """Hold sim time at ``t`` (a frame's capture) until its reader is done with it."""
        with self._cond:
            self._release_locked()
            self.clock.add_hold(t)
            self._held, self._state, self._since = t, "in_flight", time.monotonic()

    def delivered(self) -> None:
        """The driver has queued the frame: without a pacing reader the hold ends now."""
        with self._cond:
            if self._state == "in_flight":
                if self.paced:
                    self._state, self._since = "queued", time.monotonic()
                else:
                    self._release_locked()

    def taken(self) -> None:
        """The reader got the frame; its next read ends the hold."""
        with self._cond:
            if self._state in ("in_flight", "queued"):
                self._state, self._since = "taken", time.monotonic()

    def reader_done(self) -> None:
        """The reader asks for the next frame: it is done with the one it took."""
        with self._cond:
            if self._state == "taken":
                self._release_locked()

    def set_paced(self, enable: bool) -> None:
        with self._cond:
            self.paced = bool(enable)
            if not enable:
                self._release_locked()

    def settle(self) -> None:
        """Wait until the frame in flight is let go, dropping a hold that outlived its budget."""
        with self._cond:
            while self._state != "free":
                budget = LOST_AFTER if self._state == "in_flight" else BUSY_AFTER
                left = self._since + budget - time.monotonic()
                if left <= 0:
                    self.dropped_holds += 1
                    self._release_locked()
                    return
                self._cond.wait(left)

    def release(self) -> None:
        with self._cond:
            self._release_locked()

    def _release_locked(self) -> None:
        held, self._held, self._state = self._held, None, "free"
        if held is not None:
            self.clock.release_hold(held)
        self._cond.notify_all()


class SimFrameSource:
    """A :class:`~.realsense_source.FrameSource` reading the (opened) sim camera.

    Frames come at the sim camera's rate of sim time; ``fps`` is that rate
    rounded (a RealSense stream's rate is a whole number). Before the world has
    started moving and after it has closed this returns None, so the
    emulator's pump simply asks again.
    """

    def __init__(self, camera: SimCamera, handover: FrameHandover | None = None) -> None:
        self.camera = camera
        self.clock = camera.clock
        self.handover = handover or FrameHandover(camera.clock)
        rate = camera.sim.params.camera_rate_hz
        self._fps = max(1, int(round(rate)))
        if not math.isclose(self._fps, rate, abs_tol=1e-9):
            raise ValueError(f"the RealSense path needs a whole frame rate; sim.camera_rate_hz is {rate:g}")
        self._intr = camera.intrinsics
        self._closed = threading.Event()
        self.frames = 0
        self._renders: collections.deque[tuple[float, int]] = collections.deque(maxlen=16)   # (stamp, sim seq)
        self._pacing = False

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intr

    @property
    def fps(self) -> int:
        return self._fps

    def next_frame(self, timeout: float) -> SourceFrame | None:
        if self._closed.is_set():
            self._closed.wait(timeout)
            return None
        if not self.handover.wait_receiver(0.0):
            self.idle()           # nobody streams: render nothing, hold nothing (see the module doc)
            self.handover.wait_receiver(timeout)
            return None
        if not self._pacing:
            # the sim camera holds time from each delivery until this source reads again, so nothing
            # moves between a capture and the hand-over's own hold on it
            self._pacing = True
            self.camera.pace_to_reader(True)
        self.handover.settle()
        try:
            frame = self.camera.read(max(timeout, 1.5 / self._fps))
        except DriverTimeout:
            return None
        except DriverError:        # the world closed under us: the provider is shutting down
            self._closed.set()
            return None
        self.handover.hold(self.clock.now())
        self.frames += 1
        self._renders.append((frame.stamp, frame.seq))
        return SourceFrame(frame.color, frame.depth, frame.stamp, self._intr)

    def seq_at(self, stamp: float) -> int | None:
        """The sim camera's frame number of the render captured at ``stamp`` (within half a period)."""
        best = min(list(self._renders), key=lambda r: abs(r[0] - stamp), default=None)
        if best is None or abs(best[0] - stamp) > 0.5 / self._fps:
            return None
        return best[1]

    def idle(self) -> None:
        """The emulator will not read for a while (paused, unplugged, nobody streaming): hold nothing.

        Lets go of the frame in flight and of the sim camera's pacing; the next
        :meth:`next_frame` paces it again and gets the frame due then.
        """
        self.handover.release()
        if self._pacing:
            self._pacing = False
            self.camera.pace_to_reader(False)

    def close(self) -> None:
        self._closed.set()
        self.handover.release()
        self._pacing = False
        self.camera.pace_to_reader(False)
