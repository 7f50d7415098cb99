"""CanBase: the differential base on two ODrive axes, CANSimple 0.6 over python-can.

Lifecycle on the wire:

* ``open()``: for each axis Clear_Errors, Set_Controller_Mode (VELOCITY_CONTROL,
  PASSTHROUGH: the control loop already shapes its commands, and a ramp on
  the ODrive would turn ``stop()`` into a slow-down), Set_Input_Vel 0 and
  Set_Axis_State CLOSED_LOOP_CONTROL; then wait, at most ``open_timeout``
  seconds, for heartbeats showing both axes in closed loop without error,
  else close again and raise naming the axis and what its heartbeat said.
* ``set_velocity()``: the twist becomes axis rev/s and is sent at once from
  the caller's thread (one bounded, non-blocking send per axis); the resend
  thread (:mod:`.sender`) repeats it and sends zero at the deadline.
* ``stop()``: zero at once, from any thread, in any state (a no-op when closed).
* ``close()``: zero, Set_Axis_State IDLE, threads stopped, bus shut down.

The ODrive's own watchdog: CANSimple 0.6 has no message that sets
``axis.config.watchdog_timeout`` or ``enable_watchdog`` (the DBC's only
generic write is RxSdo, whose endpoint ids come from each firmware build's
``flat_endpoints.json``, so a hard-coded id could write the wrong property).
They are therefore configured on the ODrive itself (odrivetool:
``axis.config.enable_watchdog = True``, ``axis.config.watchdog_timeout = T``,
``save_configuration()``), and ``[can] watchdog_timeout`` tells the driver
that ``T`` so it resends setpoints every ``T / 5``. In 0.6 Set_Input_Vel and
Set_Axis_State feed the watchdog; the emulator honours exactly that.

Recovery: ODrive errors latch until Clear_Errors. ``stop()`` on a faulted axis
(an error, or not in closed loop) re-arms it — Clear_Errors and closed loop at
zero velocity — at most once per :data:`REARM_INTERVAL`: holding still in
closed loop is what "stopped" means for this base, and the safety layer's
latch, not the axis, is what keeps the robot from moving on. A fault whose
cause persists (an over-current) comes straight back and stays FAULT.
"""

from __future__ import annotations

import logging
import math
import threading
from typing import Any

from ...clock import Clock
from ...errors import CommandRejected, DriverError
from ..interfaces import Base
from ..types import FaultCode, Health, HealthState, Odometry
from .axis import AxisMonitor
from .bus import BusOpener, BusPort
from .odometry import DiffDriveOdometry, WheelGeometry
from .protocol import AxisState, Cmd, Codec, ControlMode, InputMode
from .receiver import Receiver
from .sender import SetpointSender

log = logging.getLogger(__name__)

#: how long open() waits for both axes to report closed loop, s
OPEN_TIMEOUT = 1.0
#: setpoints are resent this many times per ODrive watchdog timeout
RESENDS_PER_WATCHDOG = 5
#: stop() re-arms a faulted axis at most this often, s
REARM_INTERVAL = 1.0
LABEL = "can base"


class CanBase(Base):
    """A :class:`~fetchd.drivers.interfaces.Base` on two ODrive axes (left, right)."""

    def __init__(self, clock: Clock, open_bus: BusOpener, codec: Codec, geometry: WheelGeometry,
                 nodes: tuple[int, int], watchdog_timeout: float, heartbeat_timeout: float,
                 open_timeout: float = OPEN_TIMEOUT) -> None:
        super().__init__(clock)
        if nodes[0] == nodes[1]:
            raise DriverError(f"{LABEL}: left and right node ids must differ, both are {nodes[0]}")
        self._open_bus = open_bus
        self._codec = codec
        self.geometry = geometry
        self.nodes = nodes
        self.watchdog_timeout = watchdog_timeout
        self.heartbeat_timeout = heartbeat_timeout
        self.open_timeout = open_timeout
        self.axes = [AxisMonitor(side, node, codec, heartbeat_timeout)
                     for side, node in zip(("left", "right"), nodes)]
        self._odometry = DiffDriveOdometry(geometry, clock.now())
        self._life = threading.Lock()      # open/close against each other and stop()
        self._port: BusPort | None = None
        self._receiver: Receiver | None = None
        self._sender: SetpointSender | None = None
        self._last_rearm = -math.inf

    # -- lifecycle ---------------------------------------------------------------------------

    @property
    def is_open(self) -> bool:
        return self._sender is not None

    def open(self) -> None:
        with self._life:
            if self._sender is not None:
                return
            bus = self._open_bus()
            port = BusPort(bus, self.clock.now)
            now = self.clock.now()
            for axis in self.axes:
                axis.reset(now)
            self._odometry.reset(now)
            receiver = Receiver(port, self._codec, self.axes, self._odometry, self.clock,
                                self._ask_errors)
            receiver.start()
            self._port, self._receiver = port, receiver
            sender = SetpointSender(self.clock, self.watchdog_timeout / RESENDS_PER_WATCHDOG,
                                    self._send_pair)
            try:
                for axis in self.axes:
                    self._arm(axis)
                sender.start()          # zeros from now on: they feed the watchdog while we wait
                failed = self._await_closed_loop()
                if failed:
                    raise DriverError(
                        f"{LABEL}: no axis reported closed loop within {self.open_timeout:.1f} s of "
                        f"Set_Axis_State CLOSED_LOOP_CONTROL on {self._where()}: "
                        + "; ".join(a.describe_state() for a in failed)
                        + (f"; {port.failure[1]}" if port.failure else ""))
            except BaseException:
                sender.stop()
                self._teardown(port, receiver)
                raise
            self._sender = sender

    def _await_closed_loop(self) -> list[AxisMonitor]:
        """The axes not in closed loop after waiting at most ``open_timeout`` s for them.

        On a wall clock: a condition wait. On a lockstep clock time moves only
        when someone steps it, so this steps it (as a passive waiter on the
        simulator's clock does), else no heartbeat could ever arrive.
        """
        if self.clock.realtime:
            return [a for a in self.axes if not a.wait_closed_loop(self.open_timeout)]
        end = self.clock.now() + self.open_timeout
        while not all(a.armed() for a in self.axes) and self.clock.now() < end:
            self.clock.sleep_until(min(end, self.clock.now() + 0.01))
        return [a for a in self.axes if not a.armed()]

    def close(self) -> None:
        with self._life:
            sender, port, receiver = self._sender, self._port, self._receiver
            if sender is None:
                return
            self._sender = None
            try:
                sender.halt()
                sender.stop()
                for axis in self.axes:
                    self._send(axis.node, Cmd.SET_AXIS_STATE,
                               {"Axis_Requested_State": AxisState.IDLE})
            except Exception:   # close never raises (interfaces.Device)
                log.exception("%s: closing the axes failed", LABEL)
            self._teardown(port, receiver)

    def _teardown(self, port: BusPort, receiver: Receiver) -> None:
        receiver.stop()
        port.shutdown()
        self._port, self._receiver = None, None

    def _where(self) -> str:
        port = self._port
        return getattr(port.bus, "channel_info", "the bus") if port else "the bus"

    # -- commands ----------------------------------------------------------------------------

    def set_velocity(self, linear: float, angular: float, deadline: float) -> None:
        v = _finite("linear velocity", linear)
        w = _finite("angular velocity", angular)
        d = _finite("deadline", deadline)
        sender = self._sender
        if sender is None:
            raise DriverError(f"{LABEL} is not open; call open() first")
        left, right = self.geometry.wheel_rev_s(v, w)
        sender.command(left, right, d)

    def stop(self) -> None:
        """Zero velocity now; re-arm a faulted axis (rate-limited). Never raises, never blocks long."""
        try:
            sender = self._sender
            if sender is None:
                return
            sender.halt()
            self._rearm_faulted()
        except Exception:   # stop() is the watchdog's last resort: it must not raise
            log.exception("%s: stop failed", LABEL)

    def _rearm_faulted(self) -> None:
        now = self.clock.now()
        faulted = [a for a in self.axes if (hb := a.last_heartbeat) is not None
                   and (hb.axis_error or hb.state != AxisState.CLOSED_LOOP_CONTROL)]
        if faulted and now - self._last_rearm >= REARM_INTERVAL:
            self._last_rearm = now
            for axis in faulted:
                log.warning("%s: re-arming %s", LABEL, axis.describe_state())
                self._arm(axis)

    def _arm(self, axis: AxisMonitor) -> None:
        self._send(axis.node, Cmd.CLEAR_ERRORS, {"Identify": 0})
        self._send(axis.node, Cmd.SET_CONTROLLER_MODE,
                   {"Control_Mode": ControlMode.VELOCITY_CONTROL, "Input_Mode": InputMode.PASSTHROUGH})
        self._send(axis.node, Cmd.SET_INPUT_VEL, {"Input_Vel": 0.0, "Input_Torque_FF": 0.0})
        self._send(axis.node, Cmd.SET_AXIS_STATE,
                   {"Axis_Requested_State": AxisState.CLOSED_LOOP_CONTROL})

    def _send_pair(self, left: float, right: float) -> None:
        for node, vel in zip(self.nodes, (left, right)):
            self._send(node, Cmd.SET_INPUT_VEL, {"Input_Vel": vel, "Input_Torque_FF": 0.0})

    def _send(self, node: int, cmd: int, signals: dict[str, Any]) -> bool:
        port = self._port
        if port is None:
            return False
        arb, data = self._codec.encode(node, cmd, signals)
        return port.send(arb, data)

    def _ask_errors(self, axis: AxisMonitor) -> None:
        """A new axis error: ask Get_Error (remote frame) for the disarm reason, for health()."""
        port = self._port
        if port is not None:
            arb, _ = self._codec.encode(axis.node, Cmd.GET_ERROR,
                                        {"Active_Errors": 0, "Disarm_Reason": 0})
            port.send(arb, b"", remote=True, dlc=self._codec.length(Cmd.GET_ERROR))

    # -- readings ----------------------------------------------------------------------------

    def service(self) -> None:
        """Do what is due on the wire now (resend, zero at the deadline); a lockstep clock's hook."""
        sender = self._sender
        if sender is not None:
            sender.service()

    def rx_progress(self) -> tuple[object, int] | None:
        """``(receiver session, frames it has handled)`` while open, else None (lockstep settling)."""
        receiver = self._receiver
        return (receiver, receiver.taken) if receiver is not None else None

    def odometry(self) -> Odometry:
        if self._sender is None:
            raise DriverError(f"{LABEL} is not open; call open() first")
        return self._odometry.read()

    def wire_stats(self) -> dict:
        """What the receive thread counted (frames routed, dropped by kind, error frames...)."""
        receiver = self._receiver
        stats = receiver.snapshot() if receiver is not None else {}
        port = self._port
        if port is not None:
            stats.update(sent=port.sent, send_failed=port.failed)
        return stats

    def health(self) -> Health:
        port, receiver = self._port, self._receiver
        if self._sender is None or port is None or receiver is None:
            return Health(HealthState.FAULT, f"{LABEL} is not open")
        now = self.clock.now()
        if receiver.bus_off_since is not None:
            return Health(HealthState.FAULT, f"{LABEL}: CAN bus-off since {now - receiver.bus_off_since:.2f} s "
                                             f"ago on {self._where()}", FaultCode.DEVICE_ERROR)
        if port.failure is not None:
            return Health(HealthState.FAULT, f"{LABEL}: {port.failure[1]}", FaultCode.DEVICE_ERROR)
        faults = [h for a in self.axes if (h := a.health(now, armed=True)) is not None]
        if faults:
            reason = "; ".join(h.reason for h in faults)
            foreign = receiver.foreign_since(now - self.heartbeat_timeout)
            if foreign:
                reason += "; frames seen from unexpected node id(s) " + ", ".join(map(str, foreign))
            code = next((h.code for h in faults if h.code is FaultCode.DEVICE_ERROR), faults[0].code)
            return Health(HealthState.FAULT, f"{LABEL}: {reason}", code)
        last_err = receiver.last_error_frame
        if last_err is not None and now - last_err <= self.heartbeat_timeout:
            return Health(HealthState.FAULT, f"{LABEL}: CAN error frames on {self._where()} "
                                             f"({receiver.error_frames} so far, the last "
                                             f"{now - last_err:.2f} s ago)", FaultCode.DEVICE_ERROR)
        return Health.ok()

    def __repr__(self) -> str:
        return f"CanBase(nodes={self.nodes}, open={self.is_open})"


def _finite(what: str, value: float) -> float:
    """``value`` as a float, or CommandRejected: nothing non-finite may reach the wire."""
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise CommandRejected(f"{LABEL}: {what} must be a finite number, got {value!r}") from None
    if not math.isfinite(v):
        raise CommandRejected(f"{LABEL}: {what} must be a finite number, got {value!r}")
    return v
