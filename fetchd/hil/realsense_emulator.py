"""The RealSense emulator: a librealsense ``software_device`` the real driver streams from.

Why: the ``realsense`` driver's code -- enumeration by serial, pipeline,
config, ``rs.align``, the frame queue, the clock estimate, unplug handling --
should run in the harness exactly as on the robot, with only the camera
itself simulated. librealsense's own software device is that camera: a depth
sensor (Z16, depth units 1 mm) and a colour sensor (RGB8), each with
intrinsics, the depth sensor ``baseline`` metres beside the colour one
(extrinsics registered between the profiles), frames injected with hardware
timestamps on an emulated device clock (its own offset and drift, restarted
on every replug) and ``actual_fps`` metadata, without which the pipeline's
syncer never pairs injected frames. Depth from the source, registered to
colour, is warped into the depth sensor's view first (:mod:`.realsense_warp`),
so the driver's ``rs.align`` maps it back for real.

How the driver finds it (pyrealsense2 2.59): ``software_device.add_to(ctx)``
registers the device in the context only through a weak reference, which
the library drops as soon as ``add_to`` returns -- the device would never be
enumerated. :class:`EmulatedContext` is a real ``rs.context`` (its device
mask asks for software devices only) that keeps the device list handed to its devices-changed
callback, which holds the registration alive, and passes the event on to the
callback the driver installs. The driver then finds the camera by serial in
``ctx.query_devices()`` and opens ``rs.pipeline(ctx)`` as on the robot.

Faults:

* :meth:`RealSenseEmulator.pause` -- frames stop (the source is not read); the
  driver's health goes stale, then FAULT after its ``frame_timeout``.
* :meth:`RealSenseEmulator.unplug` -- frames stop and the device leaves the
  enumeration. A software device cannot raise librealsense's "removed"
  event, so the driver learns of it the way it learns of any camera that
  vanished without one: no frameset for ``frame_timeout``, then the pipeline
  is torn down and the serial is not found any more -> FAULT "disconnected"
  naming the serial. (On the robot the removal callback makes that immediate.)
* :meth:`RealSenseEmulator.replug` -- the device is added back, which *does*
  raise the devices-changed event the driver waits on; it reconnects at once.
"""

from __future__ import annotations

import collections
import json
import threading
from dataclasses import dataclass

import numpy as np
import pyrealsense2 as rs

from ..drivers.types import Intrinsics
from .realsense_source import FrameSource, SourceFrame
from .realsense_warp import to_z16, warp_depth

DEPTH_UNITS = 0.001
#: how many recent injections are remembered (frame number, stamp, when it was produced)
RECENT = 512


@dataclass(frozen=True)
class EmulatorSpec:
    """What the emulated camera is: identity, geometry, and its clock.

    ``baseline``: the depth sensor's origin sits this far along the colour
    camera's -x (left of it, as a D435's left imager sits left of its colour
    sensor). ``depth_intrinsics``: None means the colour intrinsics. The device
    clock reads ``clock_start + (t - t_plug) * (1 + drift_ppm * 1e-6)`` seconds
    at source time ``t``, ``t_plug`` being the first frame after (re)plugging.
    """

    serial: str = "EMU0001"
    name: str = "Intel RealSense D435 (emulated)"
    baseline: float = 0.015
    depth_intrinsics: Intrinsics | None = None
    clock_start: float = 12.5
    drift_ppm: float = 40.0


@dataclass(frozen=True)
class Injected:
    """One frame put on the wire: its number, source stamp, and source-clock time it was produced."""

    number: int
    stamp: float
    produced: float


def _rs_intrinsics(intr: Intrinsics) -> "rs.intrinsics":
    i = rs.intrinsics()
    i.width, i.height = intr.width, intr.height
    i.fx, i.fy, i.ppx, i.ppy = intr.fx, intr.fy, intr.cx, intr.cy
    i.model = rs.distortion.none
    i.coeffs = [0.0] * 5
    return i


class EmulatedContext(rs.context):
    """A librealsense context for software devices, keeping the emulator's device enumerated.

    ``set_devices_changed_callback`` keeps librealsense's one-callback-per-
    context contract: the driver's callback replaces the previous one, and
    receives every event after the context has taken what it keeps.
    """

    def __init__(self) -> None:
        super().__init__(json.dumps({"device-mask": int(rs.product_line.sw_only)}))
        self._lock = threading.Lock()
        self._held: "rs.device_list | None" = None
        self._user_callback = None
        super().set_devices_changed_callback(self._on_change)

    def _on_change(self, info: "rs.event_information") -> None:
        added = info.get_new_devices()
        with self._lock:
            if len(added):
                self._held = added
            callback = self._user_callback
        if callback is not None:
            callback(info)

    def set_devices_changed_callback(self, callback) -> None:
        with self._lock:
            self._user_callback = callback

    def release(self) -> None:
        """Let go of the emulated device's registration (it leaves the enumeration once unused)."""
        with self._lock:
            self._held = None


class RealSenseEmulator:
    """A software D400 fed by ``source``, pumping frames on a thread of its own from construction."""

    def __init__(self, source: FrameSource, spec: EmulatorSpec = EmulatorSpec()) -> None:
        self.source = source
        self.spec = spec
        self.color_intrinsics = source.intrinsics
        self.depth_intrinsics = spec.depth_intrinsics or source.intrinsics
        self.fps = int(source.fps)
        # depth -> colour: a point at the depth origin is at (-baseline, 0, 0) in the colour frame
        self.depth_to_color_rotation = np.eye(3)
        self.depth_to_color_translation = np.array([-spec.baseline, 0.0, 0.0])
        self._build_device()
        self._cond = threading.Condition()
        self._paused = False
        self._plugged = True
        self._stopping = False
        self._number = 0
        self._plug_stamp: float | None = None
        self._warp_cache: tuple[np.ndarray, np.ndarray] | None = None
        self._keep: collections.deque = collections.deque(maxlen=4)  # buffers librealsense may read
        self.recent: collections.deque[Injected] = collections.deque(maxlen=RECENT)
        self.injected = 0
        self._ctx = EmulatedContext()
        self._device.add_to(self._ctx)
        self._thread = threading.Thread(target=self._pump, name=f"rs-emulator-{spec.serial}", daemon=True)
        self._thread.start()

    # -- the device --------------------------------------------------------------------------

    def _build_device(self) -> None:
        dev = rs.software_device()
        dev.register_info(rs.camera_info.serial_number, self.spec.serial)
        dev.register_info(rs.camera_info.name, self.spec.name)
        dev.register_info(rs.camera_info.product_line, "D400")
        self._depth_sensor = dev.add_sensor("Stereo Module")
        self._color_sensor = dev.add_sensor("RGB Camera")
        self._depth_profile = self._add_stream(self._depth_sensor, rs.stream.depth, rs.format.z16, 2,
                                               self.depth_intrinsics, uid=0)
        self._depth_sensor.add_read_only_option(rs.option.depth_units, DEPTH_UNITS)
        self._color_profile = self._add_stream(self._color_sensor, rs.stream.color, rs.format.rgb8, 3,
                                               self.color_intrinsics, uid=1)
        ext = rs.extrinsics()
        ext.rotation = [float(x) for x in self.depth_to_color_rotation.reshape(-1)]
        ext.translation = [float(x) for x in self.depth_to_color_translation]
        self._depth_profile.register_extrinsics_to(self._color_profile, ext)
        dev.create_matcher(rs.matchers.dlr_c)
        self._device = dev

    def _add_stream(self, sensor, stream, fmt, bpp: int, intr: Intrinsics, uid: int):
        vs = rs.video_stream()
        vs.type, vs.index, vs.uid = stream, 0, uid
        vs.width, vs.height, vs.fps, vs.bpp, vs.fmt = intr.width, intr.height, self.fps, bpp, fmt
        vs.intrinsics = _rs_intrinsics(intr)
        return sensor.add_video_stream(vs, True).as_video_stream_profile()

    @property
    def serial(self) -> str:
        return self.spec.serial

    def context(self) -> EmulatedContext:
        """The context the driver opens (a provider's ``context_factory``)."""
        return self._ctx

    # -- faults ------------------------------------------------------------------------------

    def pause(self) -> None:
        """Frames stop; the device stays connected."""
        with self._cond:
            self._paused = True

    def resume(self) -> None:
        with self._cond:
            self._paused = False
            self._cond.notify_all()

    @property
    def plugged(self) -> bool:
        with self._cond:
            return self._plugged

    def unplug(self) -> None:
        """Frames stop and the device leaves the enumeration (see the module doc for how it shows)."""
        with self._cond:
            self._plugged = False
        self._ctx.release()

    def replug(self, timeout: float = 5.0) -> None:
        """Connect the device again, with its clock restarted.

        The old registration must have gone first: a driver that has not yet
        noticed the unplug still holds its pipeline. Waits up to ``timeout`` s
        for that; RuntimeError if it does not happen.
        """
        gone = threading.Event()
        for _ in range(max(1, int(timeout / 0.02))):
            if not any(d.get_info(rs.camera_info.serial_number) == self.serial
                       for d in self._ctx.query_devices()):
                break
            gone.wait(0.02)
        else:
            raise RuntimeError(f"emulated RealSense {self.serial}: still held open {timeout:g} s after "
                               "unplug (the driver has not noticed yet); cannot replug")
        with self._cond:
            self._plug_stamp = None
        self._device.add_to(self._ctx)
        with self._cond:
            self._plugged = True
            self._cond.notify_all()

    # -- the pump ----------------------------------------------------------------------------

    def _pump(self) -> None:
        # a source that holds time for the frames it hands out (the HIL's sim source) offers idle():
        # called whenever the pump stops reading, so a paused or unplugged camera freezes nothing
        idle = getattr(self.source, "idle", None)
        while True:
            with self._cond:
                ready = self._stopping or (self._plugged and not self._paused)
            if not ready and idle is not None:
                idle()
            with self._cond:
                self._cond.wait_for(lambda: self._stopping or (self._plugged and not self._paused))
                if self._stopping:
                    return
            frame = self.source.next_frame(0.1)
            if frame is None:
                continue
            produced = self.source_now()
            with self._cond:
                if self._stopping:
                    return
                ready = self._plugged and not self._paused
                if ready:
                    self._inject(frame, produced)
            if not ready and idle is not None:
                idle()          # paused between the read and the injection: that frame goes nowhere

    def injections(self) -> list[Injected]:
        """The recent frames put on the wire, oldest first (a snapshot)."""
        with self._cond:
            return list(self.recent)

    def source_now(self) -> float:
        clock = getattr(self.source, "clock", None)
        return clock.now() if clock is not None else float("nan")

    def device_time(self, stamp: float) -> float:
        """The emulated device clock (s) at source time ``stamp`` (call with the lock held)."""
        if self._plug_stamp is None:
            self._plug_stamp = stamp
        return self.spec.clock_start + (stamp - self._plug_stamp) * (1.0 + self.spec.drift_ppm * 1e-6)

    def _inject(self, frame: SourceFrame, produced: float) -> None:
        if frame.intrinsics != self.color_intrinsics:
            raise ValueError(f"source frame intrinsics {frame.intrinsics} differ from the stream's "
                             f"{self.color_intrinsics}")
        depth = self._warped(frame.depth)
        z16 = np.ascontiguousarray(to_z16(depth, DEPTH_UNITS))
        rgb = np.ascontiguousarray(frame.rgb, dtype=np.uint8)
        self._keep.append((z16, rgb))
        ms = self.device_time(frame.stamp) * 1000.0
        n = self._number
        self._number += 1
        for sensor in (self._depth_sensor, self._color_sensor):
            sensor.set_metadata(rs.frame_metadata_value.actual_fps, self.fps * 1000)
        self._depth_sensor.on_video_frame(self._video_frame(z16, 2, self._depth_profile, ms, n))
        self._color_sensor.on_video_frame(self._video_frame(rgb, 3, self._color_profile, ms, n))
        self.injected += 1
        self.recent.append(Injected(n, frame.stamp, produced))

    def _video_frame(self, pixels: np.ndarray, bpp: int, profile, ms: float, number: int):
        f = rs.software_video_frame()
        f.pixels = pixels
        f.bpp = bpp
        f.stride = bpp * pixels.shape[1]
        f.timestamp = ms
        f.domain = rs.timestamp_domain.hardware_clock
        f.frame_number = number
        f.profile = profile
        if bpp == 2:
            f.depth_units = DEPTH_UNITS
        return f

    def _warped(self, depth: np.ndarray) -> np.ndarray:
        """The depth sensor's view of ``depth`` (a still scene is warped once)."""
        if self._warp_cache is not None and self._warp_cache[0] is depth:
            return self._warp_cache[1]
        warped = warp_depth(depth, self.color_intrinsics, self.depth_intrinsics,
                            self.depth_to_color_rotation, self.depth_to_color_translation)
        if not depth.flags.writeable:            # only a frozen array can be cached by identity
            self._warp_cache = (depth, warped)
        return warped

    def close(self) -> None:
        """Stop pumping (idempotent). The device stays registered until the context is dropped."""
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        if self._thread is not threading.current_thread():
            self._thread.join(timeout=5.0)
