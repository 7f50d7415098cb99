"""The receive thread: every frame off the bus validated, counted and routed to its axis.

Why one thread that owns ``recv``: frames arrive whether or not anyone asks
(the ODrive's cyclic heartbeat and encoder messages), and caching the newest
of each is cheaper and fresher than polling with remote frames (whose replies
share the cyclic ids anyway). Each frame is stamped on the daemon clock the
moment it entered the host (:func:`.bus.reception_stamp`).

Nothing from the wire can crash this thread: error frames are bus facts
(counted, and a bus-off one remembered), and a frame that is not valid
CANSimple from one of our nodes — wrong DLC, unknown command, non-finite
float, a node id we do not drive, a command only a host sends — is dropped
and counted by kind (:attr:`Receiver.dropped`).
"""

from __future__ import annotations

import logging
import threading
from collections import Counter
from typing import Callable

import can

from .axis import AxisMonitor
from ...clock import Clock
from .bus import BusPort, reception_stamp
from .odometry import DiffDriveOdometry
from .protocol import Cmd, Codec, FrameError

log = logging.getLogger(__name__)

#: SocketCAN error-frame class bit for bus-off (linux/can/error.h CAN_ERR_BUSOFF)
CAN_ERR_BUSOFF = 0x40
#: how long one recv waits, s: bounds how late the thread notices it should stop
RECV_SLICE = 0.05
#: commands an ODrive sends to the host; anything else seen on the bus is another host's
FROM_ODRIVE = (Cmd.HEARTBEAT, Cmd.GET_ERROR, Cmd.GET_ENCODER_ESTIMATES)


class Receiver:
    """Reads the bus on its own thread until :meth:`stop`; feeds axes and odometry."""

    def __init__(self, port: BusPort, codec: Codec, axes: list[AxisMonitor],
                 odometry: DiffDriveOdometry, clock: Clock,
                 on_new_error: Callable[[AxisMonitor], None]) -> None:
        self._port = port
        self._codec = codec
        self._axes = {a.node: (i, a) for i, a in enumerate(axes)}
        self._odometry = odometry
        self._clock = clock
        self._on_new_error = on_new_error
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self.dropped: Counter[str] = Counter()
        self.foreign_nodes: Counter[int] = Counter()
        self.foreign_seen: dict[int, float] = {}     # node id -> when last heard
        self.error_frames = 0
        self.last_error_frame: float | None = None
        self.bus_off_since: float | None = None
        self.frames = 0
        #: frames taken off the bus and handled, of every kind (a lockstep clock waits on it)
        self.taken = 0

    def start(self) -> None:
        self._stop.clear()
        self._thread = threading.Thread(target=self._run, name="can-base-rx", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=1.0)
        self._thread = None

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self._port.recv(RECV_SLICE)
            if msg is None:
                if self._port.failure is not None:
                    self._stop.wait(RECV_SLICE)   # a failing bus must not spin this thread
                continue
            try:
                self.accept(msg, reception_stamp(msg, self._clock))
            except Exception:   # a bug here must not silence the wire: log, count, go on
                log.exception("can base: handling a frame failed")
                self._count("internal")
            finally:
                with self._lock:
                    self.taken += 1

    def _count(self, kind: str) -> None:
        with self._lock:
            self.dropped[kind] += 1

    def accept(self, msg: can.Message, stamp: float) -> None:
        """Validate and route one frame received at ``stamp`` (the thread's body; tests call it)."""
        if msg.is_error_frame:
            with self._lock:
                self.error_frames += 1
                self.last_error_frame = stamp
                if msg.arbitration_id & CAN_ERR_BUSOFF:
                    self.bus_off_since = stamp
            return
        try:
            frame = self._codec.decode(msg.arbitration_id, bytes(msg.data),
                                       extended=msg.is_extended_id, remote=msg.is_remote_frame)
        except FrameError as exc:
            self._count(exc.kind)
            return
        entry = self._axes.get(frame.node)
        if entry is None:
            with self._lock:
                self.foreign_nodes[frame.node] += 1
                self.foreign_seen[frame.node] = stamp
            self._count("foreign_node")
            return
        if frame.remote or frame.cmd not in FROM_ODRIVE:
            self._count("host_command")
            return
        with self._lock:
            self.frames += 1
            self.bus_off_since = None    # a node got through: the controller is back on the bus
        wheel, axis = entry
        s = frame.signals
        if frame.cmd == Cmd.HEARTBEAT:
            if axis.heartbeat(stamp, int(s["Axis_Error"]), int(s["Axis_State"]),
                              int(s["Procedure_Result"]), bool(s["Trajectory_Done_Flag"])):
                self._on_new_error(axis)
        elif frame.cmd == Cmd.GET_ENCODER_ESTIMATES:
            axis.encoder(stamp, s["Pos_Estimate"], s["Vel_Estimate"])
            self._odometry.sample(wheel, stamp, s["Pos_Estimate"], s["Vel_Estimate"])
        else:
            axis.error_report(int(s["Active_Errors"]), int(s["Disarm_Reason"]))

    def foreign_since(self, since: float) -> list[int]:
        """Node ids we do not drive that were heard at or after ``since`` (a wrong node id?)."""
        with self._lock:
            return sorted(n for n, t in self.foreign_seen.items() if t >= since)

    def snapshot(self) -> dict:
        """Counters for diagnostics (frames routed, dropped by kind, foreign nodes, error frames)."""
        with self._lock:
            return {"frames": self.frames, "dropped": dict(self.dropped),
                    "foreign_nodes": dict(self.foreign_nodes), "error_frames": self.error_frames,
                    "last_error_frame": self.last_error_frame, "bus_off_since": self.bus_off_since}
