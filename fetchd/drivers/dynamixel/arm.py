"""DynamixelArm: the description's arm joints and a gripper, one X-series servo each.

Joint names and limits come from the robot description; which servo drives
which joint comes from ``dynamixel.arm_ids`` (base to tip). The gripper servo's
angle maps linearly onto the fingers' aperture between the configured
closed and open angles, and its Present Current is the gripper's effort
(amperes, signed as the servo reports it), which grasp verification reads as
"something is between the fingers".

Commands are checked here before anything reaches the bus (a bad joint spoils
the whole command); joints not named in a command stop where they are; at the
deadline the bus's I/O thread holds every servo where it has got to.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Mapping, Sequence

from ...clock import Clock
from ...errors import CommandRejected, DriverError
from ..fake.common import check_finite, check_targets
from ..interfaces import Arm
from ..types import GripperState, JointLimit, JointState
from .bus import DynamixelBus
from .device import BusDevice
from .servo import ServoSpec


@dataclass(frozen=True)
class GripperMap:
    """Aperture (m) <-> gripper servo angle (rad), linear between two calibrated points."""

    closed_rad: float
    open_rad: float
    aperture: tuple[float, float]       # (closed, open) metres, from the description

    def __post_init__(self) -> None:
        if not (math.isfinite(self.closed_rad) and math.isfinite(self.open_rad)) \
                or self.closed_rad == self.open_rad:
            raise ValueError(f"the gripper's closed and open servo angles must differ, got "
                             f"{math.degrees(self.closed_rad):.1f} and {math.degrees(self.open_rad):.1f} deg")

    @property
    def metres_per_rad(self) -> float:
        return (self.aperture[1] - self.aperture[0]) / (self.open_rad - self.closed_rad)

    def angle(self, aperture: float) -> float:
        return self.closed_rad + (aperture - self.aperture[0]) / self.metres_per_rad

    def aperture_at(self, angle: float) -> float:
        return self.aperture[0] + (angle - self.closed_rad) * self.metres_per_rad


class DynamixelArm(BusDevice, Arm):
    """The arm joints plus the gripper on the shared bus (the gripper servo is the last spec)."""

    label = "dynamixel arm"

    def __init__(self, clock: Clock, bus: DynamixelBus, joints: Sequence[ServoSpec],
                 limits: Mapping[str, JointLimit], gripper_spec: ServoSpec, gripper: GripperMap) -> None:
        self._names = tuple(s.joint for s in joints)
        self._joint_ids = tuple(s.servo_id for s in joints)
        self._limits = {n: limits[n] for n in self._names}
        self._gripper_id = gripper_spec.servo_id
        self._gripper = gripper
        BusDevice.__init__(self, clock, bus, [*joints, gripper_spec])
        Arm.__init__(self, clock)

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def limits(self) -> Mapping[str, JointLimit]:
        return dict(self._limits)

    @property
    def gripper_range(self) -> tuple[float, float]:
        return self._gripper.aperture

    def set_joint_targets(self, targets: Mapping[str, float], deadline: float) -> None:
        checked = check_targets(self.label, targets, self._limits)
        d = check_finite(self.label, "deadline", deadline)
        self._require_open()
        goals = {self._joint_ids[self._names.index(n)]: v for n, v in checked.items()}
        others = [sid for sid in self._joint_ids if sid not in goals]
        self._command(goals, d, others)

    def set_gripper(self, aperture: float, deadline: float) -> None:
        a = check_finite(self.label, "gripper aperture", aperture)
        lo, hi = self._gripper.aperture
        if not lo <= a <= hi:
            raise CommandRejected(f"{self.label}: gripper aperture {a:.4f} m is outside its range "
                                  f"[{lo:.3f}, {hi:.3f}] m")
        d = check_finite(self.label, "deadline", deadline)
        self._require_open()
        self._command({self._gripper_id: self._gripper.angle(a)}, d, ())

    def joint_state(self) -> JointState:
        readings = self._readings(self._joint_ids)
        return JointState(self._names, tuple(r.position for r in readings),
                          tuple(r.velocity for r in readings), (), min(r.stamp for r in readings))

    def gripper(self) -> GripperState:
        (r,) = self._readings((self._gripper_id,))
        return GripperState(self._gripper.aperture_at(r.position), r.current, r.stamp)

    def _command(self, goals, deadline, others) -> None:
        try:
            self._bus.command(goals, deadline, others)
        except KeyError:
            raise DriverError(f"{self.label} is not open; call open() first") from None
