"""The RealSense camera device: a librealsense pipeline, depth aligned to colour, on a reader thread.

Why a thread of its own: ``pipeline.wait_for_frames`` blocks, ``rs.align``
costs milliseconds a frame, and neither may touch the control loop's thread.
The reader waits for each frameset, stamps its *receive* time on the daemon
clock at once, aligns depth to colour, converts both to numpy (copies: the
library recycles its frame buffers), maps the colour frame's device timestamp
to the daemon clock (:mod:`.clock_sync`) and appends the
:class:`~fetchd.drivers.types.RGBDFrame` to a bounded queue whose oldest frame
is dropped when full, so a slow reader costs latency of at most ``queue``
frames, never memory or a blocked camera.

The link is supervised from that thread too (:mod:`.device_watch`): the
devices-changed callback reporting the camera removed, a wait that raises
(librealsense's word for a disconnect), or no frameset for ``frame_timeout``
tears the pipeline down; the camera is then looked for again until it is
back, and streaming restarts with a fresh clock estimate (a replugged camera
restarts its clock). ``health()`` says FAULT naming the serial meanwhile, and
OK again once frames flow.

``camera_pose`` cannot come from the camera: it is where the head points at
capture. The provider passes the fixed mount pose of the robot description
(head at rest); whoever owns the head (the daemon, the HIL provider) sets a
pose source with :meth:`RealSenseCamera.set_pose_source`.
"""

from __future__ import annotations

import collections
import math
import threading
import time
from typing import Any, Callable

import numpy as np
import pyrealsense2 as rs

from ...clock import Clock
from ...errors import DriverError, DriverTimeout
from ..interfaces import Camera
from ..types import FaultCode, Health, HealthState, Intrinsics, RGBDFrame
from .clock_sync import ClockSync
from .device_watch import DeviceWatch, device_serial

#: a librealsense context, or anything that behaves like one (the HIL's emulated context)
ContextFactory = Callable[[], "rs.context"]
#: capture stamp on the daemon clock -> 4x4 transform from the optical frame to the base frame
PoseSource = Callable[[float], np.ndarray]

#: D435 colour focal length at 640 px wide: the nominal intrinsics until the device gives its own
NOMINAL_FX_AT_640 = 614.0
#: frames later than this many periods, and than LATE_MIN_S, make the camera DEGRADED: a healthy
#: camera is never a period late, but a busy host delays the reader thread by tens of ms
LATE_PERIODS = 2.5
LATE_MIN_S = 0.25
#: how long the reader thread blocks in one wait, at most (it checks for close between waits)
POLL_S = 0.1


def nominal_intrinsics(width: int, height: int) -> Intrinsics:
    f = NOMINAL_FX_AT_640 * width / 640.0
    return Intrinsics(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)


def intrinsics_of(profile: "rs.video_stream_profile") -> Intrinsics:
    """fetchd intrinsics from a librealsense stream profile (both: pixel centres at integers)."""
    i = profile.get_intrinsics()
    return Intrinsics(int(i.width), int(i.height), float(i.fx), float(i.fy), float(i.ppx), float(i.ppy))


def _read_only(a: np.ndarray) -> np.ndarray:
    a.setflags(write=False)
    return a


class _Stream:
    """One started pipeline and what was read off it (the reader thread owns it)."""

    def __init__(self, pipe: "rs.pipeline", depth_scale: float, intr: Intrinsics) -> None:
        self.pipe = pipe
        self.depth_scale = depth_scale
        self.intr = intr
        self.align = rs.align(rs.stream.color)

    def stop(self) -> None:
        try:
            self.pipe.stop()
        except RuntimeError:        # already stopped, or the device is gone: nothing to release
            pass


class RealSenseCamera(Camera):
    """:class:`~fetchd.drivers.interfaces.Camera` on a RealSense D400 (or an emulated one)."""

    def __init__(self, clock: Clock, settings: Any, context_factory: ContextFactory,
                 camera_pose: PoseSource, *, reconnect_period: float = 0.5,
                 sync: Callable[[], ClockSync] = ClockSync) -> None:
        super().__init__(clock)
        self._settings = settings
        self._serial_wanted = str(settings.serial)
        self._width, self._height, self._fps = int(settings.width), int(settings.height), int(settings.fps)
        self._frame_timeout = float(settings.frame_timeout)
        self._context_factory = context_factory
        self._pose_source = camera_pose
        self._reconnect_period = float(reconnect_period)
        self._make_sync = sync
        self._cond = threading.Condition()
        self._frames: collections.deque[RGBDFrame] = collections.deque(maxlen=int(settings.queue))
        self._intr = nominal_intrinsics(self._width, self._height)
        self._is_open = False
        self._thread: threading.Thread | None = None
        self._stopping = threading.Event()
        self._watch: DeviceWatch | None = None
        self._serial = self._serial_wanted
        self._seq = 0
        self._opened_at = 0.0
        self._last_rx: float | None = None
        self._newest: float | None = None
        self._link = "streaming"          # streaming | disconnected | failed
        self._link_reason = ""
        self._malformed = ""
        #: counters a bench or a test may read
        self.dropped = 0
        self.reconnects = 0

    # -- what it is --------------------------------------------------------------------------

    @property
    def label(self) -> str:
        return f"RealSense {self._serial}" if self._serial else "RealSense camera"

    @property
    def serial(self) -> str:
        """The serial of the camera opened (the configured one, or the first found)."""
        return self._serial

    @property
    def intrinsics(self) -> Intrinsics:
        """The colour stream's intrinsics as the device reports them (nominal D435 before open)."""
        return self._intr

    def set_pose_source(self, camera_pose: PoseSource) -> None:
        """Where ``camera_pose`` comes from: stamp -> 4x4 optical-to-base (the head's measured angles)."""
        self._pose_source = camera_pose

    # -- lifecycle ---------------------------------------------------------------------------

    def open(self) -> None:
        with self._cond:
            if self._is_open:
                return
        ctx = self._context_factory()
        watch = DeviceWatch(ctx)
        try:
            device = watch.find(self._serial_wanted)
            serial = device_serial(device)
            del device
            stream = self._start(ctx, watch, serial)
        except BaseException:
            watch.close()
            raise
        with self._cond:
            self._serial = serial
            self._intr = stream.intr
            self._frames.clear()
            self._opened_at = self.clock.now()
            self._last_rx = self._newest = None
            self._link, self._link_reason, self._malformed = "streaming", "", ""
            self._watch = watch
            # a fresh stop flag per open: a reader that outlived close()'s join must not be revived
            self._stopping = stop = threading.Event()
            self._is_open = True
            # the stream goes in a box the thread empties: Thread keeps its args until it ends,
            # and a pipeline kept alive keeps an unplugged (emulated) camera enumerated
            self._thread = threading.Thread(target=self._run, args=(ctx, watch, serial, [stream], stop),
                                            name=f"realsense-{serial}", daemon=True)
            self._thread.start()

    def close(self) -> None:
        with self._cond:
            thread, watch = self._thread, self._watch
            self._is_open = False
            self._thread = self._watch = None
            self._stopping.set()
            self._frames.clear()
            self._cond.notify_all()
        if watch is not None:
            watch.close()          # wakes a reader waiting for the camera to come back
        if thread is not None and thread is not threading.current_thread():
            thread.join(timeout=5.0)

    def _start(self, ctx: "rs.context", watch: DeviceWatch, serial: str) -> _Stream:
        """Start colour + depth on camera ``serial``; DriverError saying what could not stream."""
        cfg = rs.config()
        cfg.enable_device(serial)
        cfg.enable_stream(rs.stream.depth, self._width, self._height, rs.format.z16, self._fps)
        cfg.enable_stream(rs.stream.color, self._width, self._height, rs.format.rgb8, self._fps)
        pipe = rs.pipeline(ctx)
        try:
            profile = pipe.start(cfg)
            device = profile.get_device()
            depth_scale = float(device.first_depth_sensor().get_depth_scale())
            intr = intrinsics_of(profile.get_stream(rs.stream.color).as_video_stream_profile())
        except RuntimeError as exc:
            try:
                pipe.stop()
            except RuntimeError:
                pass
            raise DriverError(
                f"RealSense {serial}: cannot stream colour RGB8 and depth Z16 at "
                f"{self._width}x{self._height} {self._fps} fps: {exc}") from exc
        watch.watch(device)
        return _Stream(pipe, depth_scale, intr)

    # -- the reader thread -------------------------------------------------------------------

    def _run(self, ctx: "rs.context", watch: DeviceWatch, serial: str, box: list[_Stream],
             stop: threading.Event) -> None:
        stream: _Stream | None = box.pop()
        sync = self._make_sync()
        waited_since = self.clock.now()
        try:
            while not stop.is_set():
                if stream is None:
                    stream = self._reconnect(ctx, watch, serial)
                    if stream is not None:
                        sync = self._make_sync()
                        waited_since = self.clock.now()
                    continue
                try:
                    ok, frames = stream.pipe.try_wait_for_frames(int(POLL_S * 1000))
                    lost = ""
                except RuntimeError as exc:
                    ok, frames, lost = False, None, str(exc)
                if watch.take_removed():
                    lost = "the camera was unplugged"
                if lost:
                    stream = self._drop(watch, stream, f"{self.label} disconnected ({lost})")
                    continue
                if not ok:
                    if self.clock.now() - waited_since > self._frame_timeout:
                        # silent: restart the pipeline, which also shows whether the camera is still there
                        stream = self._drop(watch, stream, "")
                    continue
                received = self.clock.now()
                waited_since = received
                self._deliver(stream, frames, sync, received)
                del frames
        finally:
            if stream is not None:
                stream.stop()
            watch.close()

    def _drop(self, watch: DeviceWatch, stream: _Stream, reason: str) -> None:
        watch.watch(None)
        stream.stop()
        del stream                 # the pipeline object holds the device: let it go
        if reason:
            self._set_link("disconnected", reason)
        return None

    def _reconnect(self, ctx: "rs.context", watch: DeviceWatch, serial: str) -> _Stream | None:
        """One attempt to find camera ``serial`` and stream again; waits a while if it is absent."""
        changes = watch.changes
        if watch.present(serial):
            try:
                stream = self._start(ctx, watch, serial)
            except DriverError as exc:
                self._set_link("failed", str(exc))
            else:
                with self._cond:
                    if self._link != "streaming":
                        self.reconnects += 1
                    self._link, self._link_reason = "streaming", ""
                    self._intr = stream.intr
                return stream
        else:
            with self._cond:
                if self._link == "streaming":
                    self._link, self._link_reason = "disconnected", f"{self.label} disconnected"
        watch.wait_for_change(changes, self._reconnect_period)
        return None

    def _set_link(self, link: str, reason: str) -> None:
        with self._cond:
            self._link, self._link_reason = link, reason

    def _deliver(self, stream: _Stream, frames: "rs.composite_frame", sync: ClockSync,
                 received: float) -> None:
        aligned = stream.align.process(frames)
        color_f, depth_f = aligned.get_color_frame(), aligned.get_depth_frame()
        if not color_f or not depth_f:
            return                                       # an incomplete set: the next one will do
        intr = stream.intr
        color = np.array(color_f.get_data(), dtype=np.uint8, copy=True)
        raw = np.asanyarray(depth_f.get_data())
        depth = raw.astype(np.float32) * np.float32(stream.depth_scale)
        depth[raw == 0] = np.nan                         # no return
        with self._cond:
            last = self._newest
        stamp = sync.observe(color_f.get_timestamp() / 1000.0, received)
        if last is not None and stamp <= last:           # an estimate that moved back a hair
            stamp = min(received, last + 1e-6)
        pose = np.array(self._pose_source(stamp), dtype=np.float64)
        frame = RGBDFrame(_read_only(color), _read_only(depth), intr, _read_only(pose), stamp)
        try:
            frame.validate()
        except ValueError as exc:
            with self._cond:
                self._malformed = str(exc)
            return
        with self._cond:
            if not self._is_open:
                return
            self._seq += 1
            frame = RGBDFrame(frame.color, frame.depth, intr, frame.camera_pose, stamp, self._seq)
            if len(self._frames) == self._frames.maxlen:
                self.dropped += 1
            self._frames.append(frame)
            self._last_rx, self._newest, self._malformed = received, stamp, ""
            self._cond.notify_all()

    # -- reading -----------------------------------------------------------------------------

    def read(self, timeout: float) -> RGBDFrame:
        """The oldest queued frame not yet returned; DriverTimeout if none comes within ``timeout``.

        ``timeout`` is daemon-clock seconds, and never more than that in wall
        time either (a clock that does not advance on its own cannot hold a
        reader forever).
        """
        if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout >= 0):
            raise ValueError(f"timeout must be a finite number of seconds >= 0, got {timeout!r}")
        with self._cond:
            self._require_open()
            give_up = self.clock.now() + timeout
            wall_give_up = time.monotonic() + timeout
            while True:
                self._require_open()
                if self._frames:
                    return self._frames.popleft()
                left = min(give_up - self.clock.now(), wall_give_up - time.monotonic())
                if left <= 0:
                    raise DriverTimeout(f"{self.label}: no new frame within {timeout:.3f} s"
                                        + (f" ({self._link_reason})" if self._link_reason else ""))
                self._cond.wait(left)

    def newest_stamp(self) -> float | None:
        with self._cond:
            return self._newest if self._is_open else None

    def _require_open(self) -> None:
        if not self._is_open:
            raise DriverError(f"{self.label} is not open; call open() first")

    # -- health ------------------------------------------------------------------------------

    def health(self) -> Health:
        """FAULT while unplugged, failing to stream, delivering malformed frames or silent for
        ``frame_timeout``; DEGRADED when frames are over 2.5 periods (and 0.25 s) late; else OK."""
        with self._cond:
            if not self._is_open:
                return Health(HealthState.FAULT, f"{self.label} is not open")
            if self._link != "streaming":
                return Health(HealthState.FAULT, f"{self._link_reason}; waiting for it to come back",
                              FaultCode.DEVICE_ERROR)
            if self._malformed:
                return Health(HealthState.FAULT, f"{self.label} delivers malformed frames: "
                              f"{self._malformed}", FaultCode.NONFINITE)
            now = self.clock.now()
            since = self._last_rx if self._last_rx is not None else self._opened_at
            newest = self._newest
        age = now - since
        at = f"newest captured at t={newest:.3f}" if newest is not None else "none since open"
        if age > self._frame_timeout:
            return Health(HealthState.FAULT, f"{self.label}: no frame for over "
                          f"{self._frame_timeout:g} s ({at})", FaultCode.STALE)
        late = max(LATE_PERIODS / self._fps, LATE_MIN_S)
        if age > late:
            return Health(HealthState.DEGRADED, f"{self.label}: frames over {late:.3f} s late ({at})",
                          FaultCode.STALE)
        return Health.ok()
