"""The simulated RGB-D camera: a RealSense D435-like view rendered by pybullet.

* Rendered by the renderer ``sim.renderer`` names (:mod:`.render_backend`):
  pybullet's tiny CPU renderer by default, or its EGL plugin (several times
  faster on Mesa's llvmpipe; same geometry, different shading).

* 640×480 colour with fx = fy = 614 px (scaled with width), depth registered
  to colour by construction (one render gives both), linearised from the
  depth buffer with the projection's near/far planes, NaN outside 0.2–10 m.
* Frames come at ``camera_rate_hz`` of *sim* time. ``read(timeout)`` runs on
  the caller's thread (never the control loop's): it registers a capture hold
  with the clock, waits until sim time reaches the next frame time, renders
  under the pybullet lock, releases the hold. The render therefore happens at
  exactly the first physics step at or after the frame time, whatever the
  threads do, and the stamp is that step's time. Frames are rendered lazily:
  a reader that falls behind gets the next frame, not a backlog.
* ``pace_to_reader(True)`` (the perception worker's choice on a lockstep
  clock) holds sim time from a frame's delivery until the reader asks for the
  next one, so whatever runs on the frame (detection, mapping, planning) takes
  no sim time, no frame is skipped however slow perception is in wall time,
  and runs repeat; without it a slow reader gets the next frame due.
* ``camera_pose`` comes from the head's *measured* joint angles
  (:func:`fetchd.description.camera_in_base` on the sim's description); the
  render itself uses the camera link's true pose, so the two differ only by
  what a real robot's would.

Fault knobs (``[sim]``, off by default): ``depth_noise_std`` (Gaussian, std
``σ·z²`` with σ at 1 m — stereo depth error grows with range squared),
``misregistration_px`` (depth shifted right of colour by N px; the columns it
uncovers are NaN), ``camera_latency_ms`` (a frame captured at t is delivered
at t + latency, stamped t with the pose at t — the stamp tells the truth, the
frame lags), ``drop_frame_prob`` (a frame is lost with this probability; the
reader gets the next one). All random draws come from a generator seeded by
``sim.seed``, so a faulty run is reproducible.
"""

from __future__ import annotations

import collections
import math
import threading

import cv2
import numpy as np
import pybullet as p

from ..description.kinematics import OPTICAL_IN_LINK, camera_in_base
from ..drivers.interfaces import Camera
from ..drivers.types import Intrinsics, RGBDFrame
from ..errors import DriverError, DriverTimeout
from . import robot_model as rm
from .device_base import SimDevice
from .engine import Simulation

NEAR, FAR = 0.05, 12.0          # render clip planes, metres
DEPTH_MIN, DEPTH_MAX = 0.2, 10.0  # the D435's valid depth range
LIGHT_BEHIND, LIGHT_ABOVE = 0.7, 0.7
LIGHT_AMBIENT, LIGHT_DIFFUSE, LIGHT_SPECULAR = 0.55, 0.5, 0.05
SEGMENTATION_KEEP = 8            # frames whose masks stay available to the ground-truth detector


def projection_matrix(intr: Intrinsics, near: float = NEAR, far: float = FAR,
                      sample_x: float = 0.0, sample_y: float = 1.0) -> list[float]:
    """OpenGL projection (column-major) reproducing pinhole ``intr`` in pybullet's pixel grid.

    A renderer samples column i at NDC x = 2(i + sample_x)/w − 1 and row j
    (from the top) at NDC y = 1 − 2(j + sample_y)/h. The tiny renderer's
    (0, 1) — pixel corners, not centres, the defaults here — was measured by
    back-projecting rendered floor depth against the analytic floor plane (a
    half-pixel error there is 4 mm of depth at 1.5 m); OpenGL (the EGL
    plugin) samples centres, (0.5, 0.5). The matrix puts pixel (cx, cy) on the
    optical axis under the renderer's convention.
    """
    w, h = intr.width, intr.height
    m = np.zeros((4, 4))
    m[0, 0] = 2 * intr.fx / w
    m[1, 1] = 2 * intr.fy / h
    m[0, 2] = 1 - 2 * (intr.cx + sample_x) / w
    m[1, 2] = 2 * (intr.cy + sample_y) / h - 1
    m[2, 2] = -(far + near) / (far - near)
    m[2, 3] = -2 * far * near / (far - near)
    m[3, 2] = -1.0
    return m.T.reshape(-1).tolist()


def light_direction(cam_world: np.ndarray) -> list[float]:
    """Where the light comes from: above and behind the camera, by LIGHT_BEHIND : LIGHT_ABOVE.

    A fixed sun leaves every wall that faces away from it in flat ambient grey,
    and objects in front of such a wall lose the contrast YOLO needs; light
    from over the camera's shoulder (a ceiling light behind the robot) lights
    whatever the camera faces, as the rooms of real photos are lit. Measured
    with scripts/sim_recall.py: a bottle on a table went from no detection to
    0.5 median confidence at 1 m, a bowl on a table from 0.33 to 0.6.
    """
    forward = cam_world[:3, 2]
    d = -LIGHT_BEHIND * forward + np.array([0.0, 0.0, LIGHT_ABOVE])
    return (d / np.linalg.norm(d)).tolist()


def view_matrix(cam_world: np.ndarray) -> list[float]:
    """OpenGL view matrix (column-major) for a camera optical frame (x right, y down, z forward)."""
    gl_from_optical = np.diag([1.0, -1.0, -1.0, 1.0])
    view = gl_from_optical @ np.linalg.inv(cam_world)
    return view.T.reshape(-1).tolist()


def linearise_depth(buf: np.ndarray, near: float = NEAR, far: float = FAR) -> np.ndarray:
    """Depth-buffer values in [0, 1] → z distance along the optical axis, metres."""
    return (far * near / (far - (far - near) * buf)).astype(np.float32)


class SimCamera(SimDevice, Camera):
    """A :class:`~fetchd.drivers.interfaces.Camera` rendering the simulated head camera."""

    def __init__(self, sim: Simulation, clock) -> None:
        Camera.__init__(self, clock)
        self._init_sim(sim)
        prm = sim.params
        self._intr = rm.camera_intrinsics(prm.camera_width, prm.camera_height)
        self._renderer = sim.renderer
        self._proj = projection_matrix(self._intr, sample_x=self._renderer.sample_x,
                                       sample_y=self._renderer.sample_y)
        self._period = 1.0 / prm.camera_rate_hz
        self._latency = prm.camera_latency_ms / 1000.0
        self._rng = np.random.Generator(np.random.PCG64(prm.seed * 31 + 11))
        self._next_k = 0
        self._seq = 0
        self._queue: collections.deque = collections.deque(maxlen=64)   # (deliver_at, frame)
        self._read_lock = threading.Lock()
        self.keep_segmentation = False
        self._masks: collections.OrderedDict[int, np.ndarray] = collections.OrderedDict()
        self.frames_rendered = 0
        self.frames_dropped = 0
        self._paced = False
        self._pending_hold: float | None = None
        self._handoff: float | None = None   # the reader's hold-over while it reads (see read)
        self._hold_lock = threading.Lock()  # pace_to_reader(False) may come from another thread

    @property
    def intrinsics(self) -> Intrinsics:
        return self._intr

    def open(self) -> None:
        self._open_common()
        self._next_k = max(self._next_k, math.ceil(self.clock.now() / self._period - 1e-9))

    def close(self) -> None:
        self.pace_to_reader(False)
        self._close_common()

    def pace_to_reader(self, enable: bool) -> bool:
        """Freeze sim time from each frame's delivery until the reader asks for the next one.

        With this on, whatever the reader does with a frame (detection, mapping,
        planning) takes no sim time, so a lockstep run is deterministic and the
        robot's decisions do not depend on how fast the host is; the
        ``camera_latency_ms`` knob is how latency is modelled instead.
        """
        with self._hold_lock:
            self._paced = bool(enable)
        if not enable:
            self._release_reader_hold()
        return True

    def _release_reader_hold(self) -> None:
        with self._hold_lock:
            held, self._pending_hold = self._pending_hold, None
        if held is not None:
            self.clock.release_hold(held)

    def _deliver(self, frame: RGBDFrame) -> RGBDFrame:
        with self._hold_lock:
            if self._paced and self._pending_hold is None:
                self._pending_hold = self.clock.now()
                self.clock.add_hold(self._pending_hold)
        return frame

    # -- reading -------------------------------------------------------------------------
    def read(self, timeout: float) -> RGBDFrame:
        if not (isinstance(timeout, (int, float)) and math.isfinite(timeout) and timeout >= 0):
            raise DriverError(f"sim camera: timeout must be a finite number >= 0, got {timeout!r}")
        with self._read_lock:
            self._require_open()
            with self._hold_lock:
                paced = self._paced
            if paced:   # hold at the next thing this read waits for before letting go of the frame
                self._move_handoff(self._next_event())
            self._release_reader_hold()  # the reader is done with the previous frame
            try:
                return self._next_frame(timeout)
            finally:
                self._move_handoff(None)

    def _move_handoff(self, t: float | None) -> None:
        """Keep one hold at the sim time this read waits for next (None: let go of it).

        Paced, sim time must not run past a frame the reader has not had: the hold
        on the delivered frame is released only once a hold sits at the next
        capture (or delivery), and each wait moves it on. Without the hand-over a
        reader descheduled on a loaded machine let the control loop step on for
        whole frame periods, and the frames in between were never rendered (a 5 Hz
        camera gave the navigator under 1 Hz of sim time).
        """
        old, self._handoff = self._handoff, t
        if t is not None:
            self.clock.add_hold(t)
        if old is not None:
            self.clock.release_hold(old)

    def _next_event(self) -> float:
        k = max(self._next_k, math.ceil(self.clock.now() / self._period - 1e-9))
        return min(k * self._period, self._queue[0][0] if self._queue else math.inf)

    def _wait(self, t: float) -> bool:
        if self._handoff is not None:
            self._move_handoff(t)
        return self.clock.wait_until(t)

    def _next_frame(self, timeout: float) -> RGBDFrame:
        """The next frame due (rendered when its capture time comes), or DriverTimeout."""
        give_up = self.clock.now() + timeout
        while True:
            now = self.clock.now()
            if self._queue and self._queue[0][0] <= now + 1e-9:
                return self._deliver(self._queue.popleft()[1])
            self._next_k = max(self._next_k, math.ceil(now / self._period - 1e-9))
            capture_at = self._next_k * self._period
            deliver_at = self._queue[0][0] if self._queue else math.inf
            event = min(capture_at, deliver_at)
            if event > give_up + 1e-9:
                self._move_handoff(None)
                self.clock.wait_until(give_up)
                raise DriverTimeout(f"sim camera: no frame within {timeout:.3f} s of sim time")
            if deliver_at <= capture_at:
                if not self._wait(deliver_at):
                    raise DriverTimeout("sim camera: the sim clock stopped advancing")
                continue
            self._next_k += 1
            if self._drop():
                if not self._wait(capture_at):
                    raise DriverTimeout("sim camera: the sim clock stopped advancing")
                continue
            if self._handoff is not None:
                self._move_handoff(capture_at)
            frame = self._capture_at(capture_at)
            self._queue.append((frame.stamp + self._latency, frame))

    def _drop(self) -> bool:
        prob = self.sim.params.drop_frame_prob
        if prob > 0.0 and self._rng.uniform() < prob:
            self.frames_dropped += 1
            return True
        return False

    def _capture_at(self, t: float) -> RGBDFrame:
        self.clock.add_hold(t)
        try:
            if not self.clock.wait_until(t):
                raise DriverTimeout("sim camera: the sim clock stopped advancing")
            return self._render()
        finally:
            self.clock.release_hold(t)

    def _render(self) -> RGBDFrame:
        sim, intr = self.sim, self._intr
        with sim.lock:
            if sim.closed:
                raise DriverError("sim camera: the simulation is closed")
            stamp = self.clock.now()
            (pan, _, _), (tilt, _, _) = sim.joint_states(("head_pan", "head_tilt"))
            cam_world = sim.link_world("camera_link")
            cam_world[:3, :3] = cam_world[:3, :3] @ OPTICAL_IN_LINK
            flags = 0 if self.keep_segmentation else p.ER_NO_SEGMENTATION_MASK
            _, _, rgba, depth_buf, seg = sim.render_thread.call(
                p.getCameraImage,
                intr.width, intr.height, view_matrix(cam_world), self._proj,
                shadow=0, lightDirection=light_direction(cam_world), lightAmbientCoeff=LIGHT_AMBIENT,
                lightDiffuseCoeff=LIGHT_DIFFUSE, lightSpecularCoeff=LIGHT_SPECULAR,
                renderer=self._renderer.flag, flags=flags, physicsClientId=sim.cid)
        self.frames_rendered += 1
        # RGBA → packed RGB: cv2's conversion is the same bytes as a numpy slice-and-copy, ~10× faster
        color = cv2.cvtColor(np.asarray(rgba, dtype=np.uint8).reshape(intr.height, intr.width, 4),
                             cv2.COLOR_RGBA2RGB)
        depth = linearise_depth(np.asarray(depth_buf, dtype=np.float32).reshape(intr.height, intr.width))
        depth = self._apply_depth_faults(depth)
        depth[(depth < DEPTH_MIN) | (depth > DEPTH_MAX)] = np.nan
        self._seq += 1
        if self.keep_segmentation:
            self._masks[self._seq] = np.asarray(seg, dtype=np.int32).reshape(intr.height, intr.width)
            while len(self._masks) > SEGMENTATION_KEEP:
                self._masks.popitem(last=False)
        pose = camera_in_base(sim.description.head, float(pan), float(tilt))
        for array in (color, depth, pose):    # frames are shared between threads: read-only
            array.setflags(write=False)
        return RGBDFrame(color, depth, intr, pose, stamp, self._seq)

    def _apply_depth_faults(self, depth: np.ndarray) -> np.ndarray:
        prm = self.sim.params
        if prm.depth_noise_std > 0.0:
            depth = depth + (self._rng.standard_normal(depth.shape) * prm.depth_noise_std
                             * depth.astype(np.float64) ** 2).astype(np.float32)
            np.maximum(depth, 0.0, out=depth)
        shift = prm.misregistration_px
        if shift:
            moved = np.full_like(depth, np.nan)
            if shift > 0:
                moved[:, shift:] = depth[:, :-shift]
            else:
                moved[:, :shift] = depth[:, -shift:]
            depth = moved
        return depth

    def segmentation(self, seq: int) -> np.ndarray | None:
        """The body-id mask rendered with frame ``seq`` (only while ``keep_segmentation`` is on)."""
        return self._masks.get(seq)
