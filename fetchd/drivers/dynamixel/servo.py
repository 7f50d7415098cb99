"""One servo as the bus sees it: its configuration, its latest reading and what is wrong with it.

Kept apart from the I/O thread (:mod:`.bus`) so that the judgement "is this
joint healthy?" is plain data plus a pure function of the time, testable
without a serial port, and so that ``stop()`` and ``health()`` only ever touch
this state under a lock held for a few assignments, never the wire.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..types import FaultCode
from .control_table import MAX_TICK, describe_hardware_error

#: this many failed reads in a row make a servo's link a FAULT even before its state is stale
FAILURES_FOR_FAULT = 3


@dataclass(frozen=True)
class ServoSpec:
    """What the driver sets up on a servo at open: who it is and how fast it may move."""

    servo_id: int
    joint: str                  # the joint it drives, for messages
    device: str                 # "arm" or "head", for messages
    profile_velocity: int       # Profile Velocity units (0.229 rpm)
    profile_acceleration: int   # Profile Acceleration units (214.577 rev/min^2)

    @property
    def label(self) -> str:
        return f"joint '{self.joint}' (id {self.servo_id})"


@dataclass(frozen=True)
class Reading:
    """The newest state read off one servo, SI units, stamped on the daemon clock."""

    position: float
    velocity: float
    current: float
    moving: bool
    stamp: float


class ServoState:
    """Mutable per-servo record shared by the I/O thread and the device (always under the bus lock)."""

    def __init__(self, spec: ServoSpec, goal_ticks: int, reading: Reading, present_ticks: int) -> None:
        self.spec = spec
        self.goal_ticks = goal_ticks
        #: the command's deadline on the daemon clock; None while holding
        self.deadline: float | None = None
        self.reading = reading
        self.present_ticks = present_ticks
        self.hardware_error = 0
        #: why the servo is left out of the sync read (it stopped answering); "" when it is in
        self.missing = ""
        self.retry_at = 0.0
        self.failures = 0
        self.last_failure = ""

    def hold(self) -> None:
        """Stay where the servo last said it is (goal = present) and forget any deadline."""
        self.goal_ticks = min(MAX_TICK, max(0, self.present_ticks))
        self.deadline = None

    def problem(self, now: float, stale_after: float) -> tuple[int, FaultCode, str] | None:
        """What is wrong with this servo now, or None, as ``(rank, code, reason)``.

        The rank orders causes before symptoms (a hardware error, then silence, then
        failing reads, then mere staleness), so that across a device the reason names
        the servo at the root of the trouble, not a neighbour whose data aged meanwhile.
        """
        label = self.spec.label
        if self.hardware_error:
            return (0, FaultCode.DEVICE_ERROR,
                    f"{label} reports a hardware error: {describe_hardware_error(self.hardware_error)}; "
                    f"its torque is off until it is rebooted or power-cycled")
        if self.missing:
            return 1, FaultCode.DEVICE_ERROR, f"{label} does not answer: {self.missing}"
        if self.failures >= FAILURES_FOR_FAULT:
            return (2, FaultCode.DEVICE_ERROR,
                    f"{label}: {self.failures} failed reads in a row, last: {self.last_failure}")
        age = now - self.reading.stamp
        if age > stale_after:
            return (3, FaultCode.STALE,
                    f"{label}: newest joint state is {age:.3f} s old (budget {stale_after:.3f} s)")
        return None
