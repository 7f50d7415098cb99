"""An ODrive 0.6 emulator on a CAN wire: N axes speaking CANSimple, wheels from a plant.

Why: the ``can`` base driver should run byte for byte as on the robot, with
only the far end of the wire simulated. This emulator answers on a python-can
bus exactly where the ODrives would: it decodes the host's commands with the
same DBC (:mod:`fetchd.drivers.can.protocol`), runs each axis' state machine
and watchdog (:mod:`.odrive_axis`), takes wheel motion from a
:class:`~.odrive_plant.WheelPlant`, and sends the cyclic Heartbeat and
Get_Encoder_Estimates messages at the firmware's default rates (100 ms and
10 ms); Get_Error, Heartbeat and encoder estimates also answer remote frames.

It runs either on its own thread in real time (:meth:`start`) or by hand
(:meth:`poll`, on a manual clock: deterministic tests).

Wire faults, injectable while it runs (the issue's CAN fault list):
:meth:`silence` one node, :meth:`send_error_frames`, :meth:`bus_off`,
:meth:`wrong_node_id`, :meth:`inject_axis_error` (a watchdog trip, an
over-current...), and :meth:`clear_faults`. Every host frame it takes off
the wire is kept in :attr:`received` (bounded) and offered to listeners, so a
scenario can measure the time from a fault to the first zero command.
"""

from __future__ import annotations

import logging
import threading
import time
from collections import Counter, deque
from dataclasses import dataclass
from typing import Callable, Iterable

import can

from ..clock import Clock
from ..drivers.can.bus import reception_stamp
from ..drivers.can.protocol import AxisError, Cmd, FrameError, codec
from .can_wire import FaultableBus
from .odrive_axis import AxisConfig, EmulatedAxis
from .odrive_plant import WheelPlant

log = logging.getLogger(__name__)

#: SocketCAN error classes (linux/can/error.h) carried in an error frame's id
CAN_ERR_PROT = 0x08
CAN_ERR_BUSOFF = 0x40
CAN_ERR_BUSERROR = 0x80
#: the firmware's default cyclic rates (axis.config.can.heartbeat_msg_rate_ms / encoder_msg_rate_ms)
HEARTBEAT_PERIOD = 0.100
ENCODER_PERIOD = 0.010
#: commands the emulated ODrive accepts from a host
HOST_COMMANDS = (Cmd.ESTOP, Cmd.SET_AXIS_STATE, Cmd.SET_CONTROLLER_MODE, Cmd.SET_INPUT_VEL,
                 Cmd.CLEAR_ERRORS)
#: over-current as 0.6 names it (the current controller's limit)
OVER_CURRENT = AxisError.CURRENT_LIMIT_VIOLATION


@dataclass(frozen=True)
class Received:
    """A host frame the emulator took off the wire: when (perf counter and emulator clock), what."""

    t_perf: float
    stamp: float
    node: int
    cmd: int
    signals: dict


Listener = Callable[[Received], None]


class OdriveEmulator:
    """ODrive axes ``node_ids`` on ``bus``; wheel motion from ``plant`` (keyed by node id)."""

    def __init__(self, bus: can.BusABC, node_ids: Iterable[int], plant: WheelPlant, clock: Clock,
                 config: AxisConfig | None = None, heartbeat_period: float = HEARTBEAT_PERIOD,
                 encoder_period: float = ENCODER_PERIOD, firmware: str = "0.6",
                 log_size: int = 20000) -> None:
        nodes = [int(n) for n in node_ids]
        if not nodes or len(set(nodes)) != len(nodes):
            raise ValueError(f"node ids must be distinct and at least one, got {nodes}")
        for period, name in ((heartbeat_period, "heartbeat_period"), (encoder_period, "encoder_period")):
            if not period > 0:
                raise ValueError(f"{name} must be > 0 s, got {period!r}")
        self.bus = bus
        self.plant = plant
        self.clock = clock
        self.codec = codec(firmware)
        self.heartbeat_period = heartbeat_period
        self.encoder_period = encoder_period
        now = clock.now()
        self.axes = {n: EmulatedAxis(n, now, AxisConfig(**vars(config)) if config else None)
                     for n in nodes}
        self._lock = threading.RLock()
        self._due = {n: {Cmd.HEARTBEAT: now, Cmd.GET_ENCODER_ESTIMATES: now} for n in nodes}
        self._commanded = {n: None for n in nodes}
        # faults
        self._silent: set[int] = set()
        self._answer_as: dict[int, int] = {}
        self._bus_off = False
        # records
        self.received: deque[Received] = deque(maxlen=log_size)
        self.received_by_cmd: Counter[int] = Counter()
        self.dropped: Counter[str] = Counter()
        self.sent = 0
        self._listeners: list[Listener] = []
        self._thread: threading.Thread | None = None
        self._running = threading.Event()
        self._sync_plant()

    # -- running -------------------------------------------------------------------------------

    def start(self) -> "OdriveEmulator":
        """Serve the wire on a thread, in real time, until :meth:`stop`."""
        if self._thread is None:
            self._running.set()
            self._thread = threading.Thread(target=self._run, name="odrive-emulator", daemon=True)
            self._thread.start()
        return self

    def stop(self) -> None:
        self._running.clear()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def close(self) -> None:
        """Stop and shut the emulator's bus down."""
        self.stop()
        self.bus.shutdown()

    def __enter__(self) -> "OdriveEmulator":
        return self.start()

    def __exit__(self, *exc) -> None:
        self.close()

    def _run(self) -> None:
        while self._running.is_set():
            try:
                self.poll(wait=self._until_next_due())
            except Exception:   # the emulator must outlive a bad frame or a plant hiccup
                log.exception("odrive emulator: poll failed")
                self._running.wait(0.01)

    def _until_next_due(self) -> float:
        with self._lock:
            nxt = min(t for due in self._due.values() for t in due.values())
        return min(max(0.0, nxt - self.clock.now()), self.encoder_period)

    def poll(self, wait: float = 0.0) -> None:
        """Take every pending frame (waiting up to ``wait`` s for the first), then advance time."""
        msg = self.bus.recv(wait) if wait > 0 else self.bus.recv(0.0)
        while msg is not None:
            t_perf = time.perf_counter()
            self._accept(msg, t_perf)
            msg = self.bus.recv(0.0)
        self._advance(self.clock.now())

    # -- receiving -----------------------------------------------------------------------------

    def add_listener(self, listener: Listener) -> None:
        with self._lock:
            self._listeners.append(listener)

    def remove_listener(self, listener: Listener) -> None:
        with self._lock:
            if listener in self._listeners:
                self._listeners.remove(listener)

    def _axis_for(self, wire_node: int) -> EmulatedAxis | None:
        for node, axis in self.axes.items():
            if self._answer_as.get(node, node) == wire_node:
                return axis
        return None

    def _accept(self, msg: can.Message, t_perf: float) -> None:
        with self._lock:
            if msg.is_error_frame:
                self.dropped["error_frame"] += 1
                return
            if self._bus_off:
                self.dropped["bus_off"] += 1
                return
            try:
                frame = self.codec.decode(msg.arbitration_id, bytes(msg.data),
                                          extended=msg.is_extended_id, remote=msg.is_remote_frame)
            except FrameError as exc:
                self.dropped[exc.kind] += 1
                return
            axis = self._axis_for(frame.node)
            if axis is None:
                self.dropped["other_node"] += 1
                return
            if axis.node_id in self._silent:
                self.dropped["silent"] += 1
                return
            now = reception_stamp(msg, self.clock)   # when it was on the wire, not when polled
            if frame.remote:
                self._answer_remote(axis, frame.cmd)
                return
            if frame.cmd not in HOST_COMMANDS:
                self.dropped["not_a_host_command"] += 1
                return
            axis.handle(frame.cmd, dict(frame.signals), now)
            record = Received(t_perf, now, frame.node, frame.cmd, dict(frame.signals))
            self.received.append(record)
            self.received_by_cmd[frame.cmd] += 1
            listeners = list(self._listeners)
            self._sync_plant()
        for listener in listeners:
            listener(record)

    def _answer_remote(self, axis: EmulatedAxis, cmd: int) -> None:
        if cmd == Cmd.GET_ERROR:
            self._send(axis, Cmd.GET_ERROR, axis.error_signals())
        elif cmd == Cmd.HEARTBEAT:
            self._send(axis, Cmd.HEARTBEAT, axis.heartbeat_signals())
        elif cmd == Cmd.GET_ENCODER_ESTIMATES:
            self._send_encoder(axis)
        else:
            self.dropped["remote_unanswered"] += 1

    # -- sending -------------------------------------------------------------------------------

    def _advance(self, now: float) -> None:
        with self._lock:
            for axis in self.axes.values():
                axis.tick(now)
            self._sync_plant()
            for node, due in self._due.items():
                axis = self.axes[node]
                if now >= due[Cmd.GET_ENCODER_ESTIMATES]:
                    due[Cmd.GET_ENCODER_ESTIMATES] = now + self.encoder_period
                    self._send_encoder(axis)
                if now >= due[Cmd.HEARTBEAT]:
                    due[Cmd.HEARTBEAT] = now + self.heartbeat_period
                    self._send(axis, Cmd.HEARTBEAT, axis.heartbeat_signals())

    def _sync_plant(self) -> None:
        for node, axis in self.axes.items():
            vel = axis.output_velocity()
            if vel != self._commanded[node]:
                self._commanded[node] = vel
                self.plant.command(node, vel)

    def _send_encoder(self, axis: EmulatedAxis) -> None:
        pos, vel = self.plant.measure(axis.node_id)
        self._send(axis, Cmd.GET_ENCODER_ESTIMATES, {"Pos_Estimate": pos, "Vel_Estimate": vel})

    def _send(self, axis: EmulatedAxis, cmd: int, signals: dict) -> None:
        if self._bus_off or axis.node_id in self._silent:
            return
        arb, data = self.codec.encode(self._answer_as.get(axis.node_id, axis.node_id), cmd, signals)
        self._transmit(can.Message(arbitration_id=arb, data=data, is_extended_id=False))

    def _transmit(self, msg: can.Message) -> None:
        try:
            self.bus.send(msg, timeout=0.01)
            self.sent += 1
        except can.CanError as exc:
            self.dropped["send_failed"] += 1
            log.debug("odrive emulator: send failed: %s", exc)

    # -- inspection ----------------------------------------------------------------------------

    def axis(self, node_id: int) -> EmulatedAxis:
        try:
            return self.axes[node_id]
        except KeyError:
            raise KeyError(f"no emulated axis with node id {node_id}; nodes: "
                           f"{', '.join(map(str, self.axes))}") from None

    def frames(self, cmd: int, node: int | None = None) -> list[Received]:
        """Host frames of ``cmd`` received so far (of ``node`` as addressed on the wire, if given)."""
        with self._lock:
            return [r for r in self.received if r.cmd == cmd and (node is None or r.node == node)]

    # -- fault injection -----------------------------------------------------------------------

    def silence(self, node_id: int, on: bool = True) -> None:
        """Node ``node_id`` stops (or resumes) every frame, and hears nothing (a cut stub cable)."""
        self.axis(node_id)
        with self._lock:
            (self._silent.add if on else self._silent.discard)(node_id)

    def send_error_frames(self, count: int = 1, error_class: int = CAN_ERR_PROT | CAN_ERR_BUSERROR) -> None:
        """Put ``count`` CAN error frames on the wire (what a controller reports on bit errors)."""
        if not (isinstance(count, int) and count >= 1):
            raise ValueError(f"count must be an integer >= 1, got {count!r}")
        for _ in range(count):
            self._transmit(can.Message(arbitration_id=error_class, is_error_frame=True,
                                       data=bytes(8), is_extended_id=False))

    def bus_off(self, on: bool = True) -> None:
        """The wire goes bus-off: a bus-off error frame, then silence; the driver's sends fail.

        On an in-process ``virtual`` wire from :func:`.can_wire.open_bus` every bus on the
        channel fails like a bus-off controller (sends raise, nothing arrives); on other
        wires the emulator can only fall silent after the error frame.
        """
        with self._lock:
            if on and not self._bus_off:
                self.send_error_frames(1, CAN_ERR_BUSOFF)
            self._bus_off = on
        if isinstance(self.bus, FaultableBus):
            self.bus.wire.set_bus_off(on)

    def wrong_node_id(self, node_id: int, answer_as: int | None) -> None:
        """Node ``node_id`` is configured as ``answer_as`` (None: its own id again): it sends
        and listens under that id, as an ODrive with a wrong ``axis.config.can.node_id`` would."""
        self.axis(node_id)
        with self._lock:
            if answer_as is None or answer_as == node_id:
                self._answer_as.pop(node_id, None)
            else:
                self._answer_as[node_id] = int(answer_as)

    def inject_axis_error(self, node_id: int, bits: int = AxisError.WATCHDOG_TIMER_EXPIRED,
                          persistent: bool = False) -> None:
        """The axis reports ``bits`` (0.6 error values) and disarms; ``persistent``: the cause
        stays, so the error is back right after Clear_Errors (until :meth:`clear_faults`)."""
        if not (isinstance(bits, int) and bits > 0):
            raise ValueError(f"error bits must be a positive integer (0.6 AxisError values), got {bits!r}")
        axis = self.axis(node_id)
        with self._lock:
            axis.disarm(bits)
            if persistent:
                axis.persistent_error |= int(bits)
            self._sync_plant()

    def clear_faults(self) -> None:
        """Every wire fault ends (errors already latched in an axis stay until Clear_Errors)."""
        with self._lock:
            self._silent.clear()
            self._answer_as.clear()
            for axis in self.axes.values():
                axis.persistent_error = 0
        self.bus_off(False)
