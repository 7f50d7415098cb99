"""What moves behind each emulated servo: the :class:`JointPlant` protocol and a kinematic plant.

The emulator speaks the wire; a plant is the joint on the far end. Keeping the
two apart lets the same emulator be backed by a kinematic model in tests and
by the pybullet arm and head joints in the hardware-in-the-loop harness (the
HIL provider implements :class:`JointPlant` on the simulator), so the bytes
the driver sees do not depend on which physics is behind them.

Units are SI on this side (radians, rad/s, rad/s^2, amperes); the emulator
converts to and from the control table's ticks and units.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import Mapping, Protocol

from ..clock import Clock


class JointPlant(Protocol):
    """The joints behind a bus of emulated servos, addressed by servo id.

    ``command`` is called whenever the host writes a goal, a profile or the
    torque switch; a profile of 0 means "unlimited", as on the servo (the plant
    then moves as fast as it can). ``measure`` is called on every read of a
    present value and must be cheap.
    """

    def command(self, servo_id: int, goal_rad: float, profile_vel: float, profile_acc: float,
                torque_on: bool) -> None: ...

    def measure(self, servo_id: int) -> tuple[float, float, float]:
        """``(position rad, velocity rad/s, current A)`` now."""
        ...


@dataclass
class _Joint:
    position: float
    velocity: float = 0.0
    goal: float = 0.0
    vmax: float = 0.0
    amax: float = 0.0
    torque: bool = False
    load: float = 0.0
    accel: float = 0.0


class KinematicJointPlant:
    """Profile-limited motion on an injected clock: what a position-controlled X-series does unloaded.

    Each joint runs a time-optimal approach to its goal under the profile's
    velocity and acceleration limits (a trapezoid; a goal changed in flight is
    approached from the current velocity, overshooting if it must, as the
    servo's own profile generator does). With torque off a joint stays where
    it is (there is no gravity here). Motion is integrated lazily, in steps of
    at most ``step`` seconds of the clock, whenever the plant is touched.
    The current is ``load`` (settable per joint, e.g. a gripper squeezing an
    object) plus an inertial part proportional to the acceleration.
    """

    def __init__(self, clock: Clock, positions: Mapping[int, float], *, max_speed: float = 6.0,
                 max_accel: float = 60.0, amps_per_accel: float = 0.005, step: float = 0.001) -> None:
        if not positions:
            raise ValueError("a plant needs at least one joint: positions maps servo id -> rad")
        for name, v in (("max_speed", max_speed), ("max_accel", max_accel), ("step", step)):
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a positive finite number, got {v!r}")
        self.clock = clock
        self.max_speed = max_speed
        self.max_accel = max_accel
        self.amps_per_accel = amps_per_accel
        self.step = step
        self._lock = threading.Lock()
        self._t = clock.now()
        self._joints = {int(i): _Joint(float(p), goal=float(p)) for i, p in positions.items()}

    @property
    def ids(self) -> tuple[int, ...]:
        return tuple(sorted(self._joints))

    def command(self, servo_id: int, goal_rad: float, profile_vel: float, profile_acc: float,
                torque_on: bool) -> None:
        with self._lock:
            self._advance()
            j = self._joint(servo_id)
            j.goal = float(goal_rad)
            j.vmax = min(profile_vel, self.max_speed) if profile_vel > 0 else self.max_speed
            j.amax = min(profile_acc, self.max_accel) if profile_acc > 0 else self.max_accel
            j.torque = bool(torque_on)

    def measure(self, servo_id: int) -> tuple[float, float, float]:
        with self._lock:
            self._advance()
            j = self._joint(servo_id)
            return j.position, j.velocity, j.load + self.amps_per_accel * j.accel

    def set_load(self, servo_id: int, amps: float) -> None:
        """A steady current the joint draws from now on (what squeezing an object looks like)."""
        with self._lock:
            self._joint(servo_id).load = float(amps)

    def _joint(self, servo_id: int) -> _Joint:
        try:
            return self._joints[servo_id]
        except KeyError:
            raise KeyError(f"the plant has no joint for servo id {servo_id}; it has "
                           f"{', '.join(map(str, self.ids))}") from None

    def _advance(self) -> None:
        now = self.clock.now()
        while self._t < now - 1e-12:
            dt = min(self.step, now - self._t)
            for j in self._joints.values():
                _step(j, dt)
            self._t += dt


def _step(j: _Joint, dt: float) -> None:
    if not j.torque:
        j.velocity, j.accel = 0.0, 0.0
        return
    err = j.goal - j.position
    if abs(err) < 1e-9 and abs(j.velocity) <= j.amax * dt:
        j.position, j.velocity, j.accel = j.goal, 0.0, 0.0
        return
    # the fastest speed from which the joint can still brake to rest at the goal, in steps of dt
    # (the continuous sqrt(2 a e), corrected so stepping does not overshoot)
    half = 0.5 * j.amax * dt
    brake = math.sqrt(half * half + 2.0 * j.amax * abs(err)) - half
    v_des = math.copysign(min(j.vmax, brake, abs(err) / dt), err)
    dv = max(-j.amax * dt, min(j.amax * dt, v_des - j.velocity))
    j.accel = dv / dt
    j.velocity += dv
    j.position += j.velocity * dt
