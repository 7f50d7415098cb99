"""One emulated ODrive 0.6 axis: the state machine, controller mode, errors and watchdog.

Pure logic on explicit times (no threads, no bus), so every rule can be
tested on a manual clock; :mod:`.odrive_emulator` feeds it decoded frames and
ticks it. The rules are the firmware's, as far as a velocity-controlled
wheel sees them:

* IDLE (1) and CLOSED_LOOP_CONTROL (8); a request for closed loop is refused
  while an error is set (the axis stays IDLE, procedure result DISARMED).
* Errors latch (0.6 ``ODriveError`` bits) until Clear_Errors; any error
  disarms the axis to IDLE and zeroes its setpoint; Estop sets ESTOP_REQUESTED.
* The watchdog (``axis.config.enable_watchdog``/``watchdog_timeout``, set on
  the ODrive, so given to the constructor here): in closed loop, with no
  Set_Input_Vel or Set_Axis_State for longer than the timeout, the axis
  trips WATCHDOG_TIMER_EXPIRED and idles. In 0.6 only those two feed it.
* Input modes PASSTHROUGH (the setpoint at once) and VEL_RAMP (towards it at
  ``vel_ramp_rate`` rev/s²).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..drivers.can.protocol import AxisError, AxisState, Cmd, ControlMode, InputMode

#: Procedure_Result values the emulator reports (the DBC's table)
PROCEDURE_SUCCESS = 0
PROCEDURE_DISARMED = 3


@dataclass
class AxisConfig:
    """What is configured on the ODrive itself (odrivetool), not over CANSimple."""

    watchdog_enabled: bool = True
    watchdog_timeout: float = 0.5
    vel_ramp_rate: float = 10.0          # rev/s^2, axis.controller.config.vel_ramp_rate
    vel_limit: float = 50.0              # rev/s: a larger setpoint is a VELOCITY_LIMIT_VIOLATION

    def __post_init__(self) -> None:
        for name in ("watchdog_timeout", "vel_ramp_rate", "vel_limit"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")


class EmulatedAxis:
    """The state of one ODrive axis, advanced by :meth:`handle` (a frame) and :meth:`tick` (time)."""

    def __init__(self, node_id: int, now: float, config: AxisConfig | None = None) -> None:
        self.node_id = node_id
        self.config = config or AxisConfig()
        self.state = AxisState.IDLE
        self.axis_error = 0
        self.disarm_reason = 0
        self.procedure_result = PROCEDURE_SUCCESS
        self.control_mode = ControlMode.VELOCITY_CONTROL
        self.input_mode = InputMode.PASSTHROUGH
        self.input_vel = 0.0
        self.vel_setpoint = 0.0               # after the input filter (ramp)
        self.last_feed = now
        self._last_tick = now
        #: error bits that come straight back after Clear_Errors (a cause that persists)
        self.persistent_error = 0

    @property
    def closed_loop(self) -> bool:
        return self.state == AxisState.CLOSED_LOOP_CONTROL

    def output_velocity(self) -> float:
        """What the motor is driven at: the filtered setpoint in closed loop, else nothing."""
        return self.vel_setpoint if self.closed_loop else 0.0

    def handle(self, cmd: int, signals: dict, now: float) -> None:
        """Apply one host command (decoded signals) received at ``now``."""
        self.tick(now)
        if cmd == Cmd.SET_AXIS_STATE:
            self.last_feed = now
            requested = int(signals["Axis_Requested_State"])
            if requested == AxisState.CLOSED_LOOP_CONTROL:
                if self.axis_error:
                    self.procedure_result = PROCEDURE_DISARMED
                    self.state = AxisState.IDLE
                else:
                    self.procedure_result = PROCEDURE_SUCCESS
                    self.state = AxisState.CLOSED_LOOP_CONTROL
            elif requested == AxisState.IDLE:
                self.state = AxisState.IDLE
                self.vel_setpoint = 0.0
        elif cmd == Cmd.SET_INPUT_VEL:
            self.last_feed = now
            vel = float(signals["Input_Vel"])
            if abs(vel) > self.config.vel_limit:
                self.disarm(AxisError.VELOCITY_LIMIT_VIOLATION)
                return
            self.input_vel = vel
            if self.input_mode != InputMode.VEL_RAMP:
                self.vel_setpoint = vel
        elif cmd == Cmd.SET_CONTROLLER_MODE:
            self.control_mode = int(signals["Control_Mode"])
            self.input_mode = int(signals["Input_Mode"])
        elif cmd == Cmd.CLEAR_ERRORS:
            self.axis_error = self.persistent_error
            self.disarm_reason = self.persistent_error
            self.procedure_result = PROCEDURE_SUCCESS
        elif cmd == Cmd.ESTOP:
            self.disarm(AxisError.ESTOP_REQUESTED)

    def tick(self, now: float) -> None:
        """Advance to ``now``: the watchdog, and the velocity ramp."""
        dt = max(0.0, now - self._last_tick)
        self._last_tick = max(self._last_tick, now)   # a frame dated on the wire may be older
        if not self.closed_loop:
            return
        cfg = self.config
        if cfg.watchdog_enabled and now - self.last_feed > cfg.watchdog_timeout:
            self.disarm(AxisError.WATCHDOG_TIMER_EXPIRED)
            return
        if self.input_mode == InputMode.VEL_RAMP:
            step = cfg.vel_ramp_rate * dt
            self.vel_setpoint += max(-step, min(step, self.input_vel - self.vel_setpoint))
        else:
            self.vel_setpoint = self.input_vel

    def disarm(self, bits: int) -> None:
        """An error: latch ``bits``, idle the axis, drop the setpoint (the firmware's disarm)."""
        if not self.axis_error:
            self.disarm_reason = int(bits)
        self.axis_error |= int(bits)
        self.state = AxisState.IDLE
        self.input_vel = 0.0
        self.vel_setpoint = 0.0

    def heartbeat_signals(self) -> dict:
        return {"Axis_Error": self.axis_error, "Axis_State": int(self.state),
                "Procedure_Result": self.procedure_result,
                "Trajectory_Done_Flag": 1}

    def error_signals(self) -> dict:
        return {"Active_Errors": self.axis_error, "Disarm_Reason": self.disarm_reason}
