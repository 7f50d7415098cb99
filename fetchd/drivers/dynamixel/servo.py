"""One servo as the bus sees it: its configuration, its latest reading and what is wrong with it.

Kept apart from the I/O thread (:mod:`.bus`) so that the judgement "is this
joint healthy?" is plain data plus a pure function of the time, testable
without a serial port, and so that ``stop()`` and ``health()`` only ever touch
this state under a lock held for a few assignments, never the wire.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..types import FaultCode
from .control_table import MAX_TICK, RAD_PER_TICK, RAD_S2_PER_ACC_UNIT, describe_hardware_error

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

    def aim(self, goal_ticks: int, deadline: float) -> None:
        """A new command: go to ``goal_ticks`` until ``deadline``."""
        self.goal_ticks = goal_ticks
        self.deadline = deadline

    def hold(self, now: float | None = None) -> None:
        """Come to rest as soon as the servo can, without driving back, and forget any deadline.

        Why not simply goal = present: the present position is the newest
        reading, up to a tick old, and a moving servo needs its braking
        distance to stop. A goal *behind* it makes the servo's profile brake,
        reverse and drive all the way back -- a stop that swung the arm
        0.08 rad past the reading and took 0.3 s to return to it. So the goal
        is where the servo comes to rest braking at its Profile Acceleration
        from the reading's velocity, carried forward by the reading's age
        (``now``, on the daemon clock; None: taken as 0), and never beyond the
        goal it was heading for, where it stops anyway. (The estimate is
        recomputed only on a new stop: chasing each later reading made the
        goal creep ahead of a braking servo, whose measured speed lags its
        profile's.)
        """
        v = self.reading.velocity
        accel = self.spec.profile_acceleration * RAD_S2_PER_ACC_UNIT
        age = 0.0 if now is None else max(0.0, now - self.reading.stamp)
        ahead = v * age + (v * abs(v) / (2.0 * accel) if accel > 0 else 0.0)
        # whole ticks, rounded on in the direction of motion: a goal a fraction of a tick short is
        # still one behind the servo
        rest = self.present_ticks + (math.ceil(ahead / RAD_PER_TICK - 1e-9) if ahead > 0
                                     else math.floor(ahead / RAD_PER_TICK + 1e-9))
        heading = self.goal_ticks - self.present_ticks
        if self.deadline is not None and heading * ahead > 0 and abs(heading) < abs(rest - self.present_ticks):
            rest = self.goal_ticks
        self.goal_ticks = min(MAX_TICK, max(0, rest))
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
