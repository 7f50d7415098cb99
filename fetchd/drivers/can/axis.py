"""One ODrive axis as the driver sees it: the newest heartbeat, encoder estimate and error report.

Why a class of its own: supervision is a pure judgement over what was last
heard and when — silence, an axis error, a state other than closed loop —
and keeping it apart from threads and sockets lets it be tested with plain
numbers. The receive thread feeds it (:meth:`AxisMonitor.heartbeat` and
friends, stamped on the daemon clock at reception); ``health()`` asks it.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass

from ..types import FaultCode, Health, HealthState
from .protocol import AxisState, Codec


@dataclass(frozen=True)
class Heartbeat:
    stamp: float
    axis_error: int
    state: int
    procedure_result: int
    trajectory_done: bool


@dataclass(frozen=True)
class EncoderEstimate:
    stamp: float
    pos_rev: float
    vel_rev_s: float
    seq: int


class AxisMonitor:
    """The cached state of one axis and the verdict on it (thread-safe, never blocks for long)."""

    def __init__(self, side: str, node: int, codec: Codec, heartbeat_timeout: float) -> None:
        self.side = side
        self.node = node
        self.label = f"{side} axis (node {node})"
        self._codec = codec
        self._timeout = heartbeat_timeout
        self._lock = threading.Lock()
        self._changed = threading.Condition(self._lock)
        self._hb: Heartbeat | None = None
        self._enc: EncoderEstimate | None = None
        self._errors: tuple[int, int] | None = None   # (active_errors, disarm_reason) from Get_Error
        self._since = 0.0
        self._enc_seq = 0

    def reset(self, now: float) -> None:
        """Forget everything heard (on open): silence is then measured from ``now``."""
        with self._lock:
            self._hb = None
            self._enc = None
            self._errors = None
            self._since = now

    # -- fed by the receive thread -----------------------------------------------------------

    def heartbeat(self, stamp: float, axis_error: int, state: int, procedure_result: int,
                  trajectory_done: bool) -> bool:
        """Record a heartbeat; True when it shows an error the previous one did not (ask Get_Error)."""
        with self._lock:
            new_error = bool(axis_error) and (self._hb is None or self._hb.axis_error != axis_error)
            if not axis_error:
                self._errors = None
            self._hb = Heartbeat(stamp, int(axis_error), int(state), int(procedure_result),
                                 bool(trajectory_done))
            self._changed.notify_all()
            return new_error

    def encoder(self, stamp: float, pos_rev: float, vel_rev_s: float) -> EncoderEstimate:
        with self._lock:
            self._enc_seq += 1
            self._enc = EncoderEstimate(stamp, float(pos_rev), float(vel_rev_s), self._enc_seq)
            return self._enc

    def error_report(self, active: int, disarm_reason: int) -> None:
        with self._lock:
            self._errors = (int(active), int(disarm_reason))

    # -- read by the driver ------------------------------------------------------------------

    @property
    def last_heartbeat(self) -> Heartbeat | None:
        with self._lock:
            return self._hb

    @property
    def last_encoder(self) -> EncoderEstimate | None:
        with self._lock:
            return self._enc

    def wait_closed_loop(self, timeout: float) -> bool:
        """Block (real time, at most ``timeout`` s) until a heartbeat shows closed loop, no error."""
        with self._lock:
            return self._changed.wait_for(self._armed_locked, timeout)

    def armed(self) -> bool:
        """The newest heartbeat shows closed loop without error."""
        with self._lock:
            return self._armed_locked()

    def _armed_locked(self) -> bool:
        hb = self._hb
        return hb is not None and hb.axis_error == 0 and hb.state == AxisState.CLOSED_LOOP_CONTROL

    def describe_state(self) -> str:
        """What the newest heartbeat says, for an open() failure message."""
        with self._lock:
            hb = self._hb
        if hb is None:
            return f"{self.label}: no heartbeat"
        text = f"{self.label}: in {self._codec.state_name(hb.state)}"
        if hb.axis_error:
            text += f" with {'|'.join(self._codec.error_names(hb.axis_error))}"
        return text

    def health(self, now: float, armed: bool) -> Health | None:
        """A FAULT naming this axis and what is wrong with it, or None when it is fine.

        ``armed``: the driver has put the axis in closed loop (between open and
        close), so any other state is a fault.
        """
        with self._lock:
            hb, enc, errors, since = self._hb, self._enc, self._errors, self._since
        if hb is None or now - hb.stamp > self._timeout:
            quiet = now - (hb.stamp if hb is not None else since)
            if quiet > self._timeout:
                return Health(HealthState.FAULT, f"{self.label}: no heartbeat for {quiet:.2f} s "
                                                 f"(heartbeat_timeout {self._timeout:.2f} s)",
                              FaultCode.STALE)
        if hb is not None and hb.axis_error:
            reason = f"{self.label}: {'|'.join(self._codec.error_names(hb.axis_error))}"
            if errors is not None and errors[1] and errors[1] != hb.axis_error:
                reason += f" (disarm reason {'|'.join(self._codec.error_names(errors[1]))})"
            return Health(HealthState.FAULT, reason, FaultCode.DEVICE_ERROR)
        if armed and hb is not None and hb.state != AxisState.CLOSED_LOOP_CONTROL:
            return Health(HealthState.FAULT, f"{self.label}: in {self._codec.state_name(hb.state)}, "
                                             f"not CLOSED_LOOP_CONTROL", FaultCode.DEVICE_ERROR)
        enc_quiet = now - (enc.stamp if enc is not None else since)
        if enc_quiet > self._timeout:
            return Health(HealthState.FAULT, f"{self.label}: no encoder estimate for {enc_quiet:.2f} s "
                                             f"(heartbeat_timeout {self._timeout:.2f} s)", FaultCode.STALE)
        return None
