"""DynamixelProvider: the ``dynamixel`` driver, building the arm and the head on one shared bus.

The provider is where config meets the robot description: which servo id
drives which joint (``[dynamixel]``), what the joints are called and how far
and fast they may go (the description). Those are checked once, here, so a
wrong id list or a joint range a single-turn servo cannot reach is a
ConfigError at start-up rather than a surprise on the wire. Both devices share
one :class:`~.bus.DynamixelBus` (one U2D2, one port lock, one I/O thread).

The limits it reports (:meth:`description`) are the description's, with each
joint's speed rounded down to what the servo's Profile Velocity can express,
so what the planner assumes is what the servo does.
"""

from __future__ import annotations

import math
from dataclasses import replace
from typing import Any, Mapping

from ... import settings
from ...clock import Clock
from ...description import RobotDescription
from ...description import from_config as description_from_config
from ...errors import ConfigError
from ..interfaces import Device
from ..registry import DriverProvider
from ..types import JointLimit
from . import control_table as ct
from .arm import DynamixelArm, GripperMap
from .bus import BusTiming, DynamixelBus
from .head import DynamixelHead
from .servo import ServoSpec


def dynamixel_settings(config: Mapping[str, Any]) -> Any:
    """The validated ``[dynamixel]`` section (partial configs are completed from the schema)."""
    return settings.section(config.get("dynamixel", {}) or {}, "dynamixel")


def servo_limit(limit: JointLimit) -> JointLimit:
    """``limit`` with its speed as the servo will really run it (Profile Velocity units, rounded down)."""
    return replace(limit, max_velocity=ct.velocity_units(limit.max_velocity) * ct.RAD_S_PER_VEL_UNIT)


class DynamixelProvider(DriverProvider):
    """Builds :class:`DynamixelArm` and :class:`DynamixelHead` from ``[dynamixel]`` and the description."""

    devices = frozenset({"arm", "head"})

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        s = self.settings = dynamixel_settings(config)
        self.robot = description_from_config(config)
        arm = self.robot.arm
        if len(s.arm_ids) != len(arm.names):
            raise ConfigError(f"dynamixel.arm_ids = {list(s.arm_ids)} names {len(s.arm_ids)} servos, but the "
                              f"robot description's arm has {len(arm.names)} joints: {', '.join(arm.names)}")
        ids = [*s.arm_ids, s.gripper_id, s.pan_id, s.tilt_id]
        bad = [i for i in ids if not 0 <= i <= 252]
        if bad:
            raise ConfigError(f"dynamixel: servo ids {bad} are out of range; ids are 0..252")
        dup = sorted({i for i in ids if ids.count(i) > 1})
        if dup:
            raise ConfigError(f"dynamixel: servo id(s) {dup} are used twice; arm_ids, gripper_id, pan_id "
                              f"and tilt_id must all differ")
        head = self.robot.head
        joints = {**arm.limits, "pan": head.pan.limit, "tilt": head.tilt.limit}
        for name, lim in joints.items():
            if lim.lower < -math.pi - 1e-9 or lim.upper > math.pi + 1e-9:
                raise ConfigError(f"dynamixel: joint '{name}' range [{lim.lower:.4f}, {lim.upper:.4f}] rad "
                                  f"does not fit a single turn of a position-controlled servo [-pi, pi]")
        try:
            self.gripper_map = GripperMap(math.radians(s.gripper_closed_deg),
                                          math.radians(s.gripper_open_deg), arm.gripper.aperture)
        except ValueError as exc:
            raise ConfigError(f"dynamixel: {exc}") from None
        self.arm_limits = {n: servo_limit(lim) for n, lim in arm.limits.items()}
        self.head_limits = {"pan": servo_limit(head.pan.limit), "tilt": servo_limit(head.tilt.limit)}
        self.timing = BusTiming(rate_hz=s.rate_hz, reply_timeout=s.read_timeout, stale_after=s.stale_after)
        self._bus: DynamixelBus | None = None
        #: passed to the bus (``DynamixelBus.tick_guard``); the hardware-in-the-loop harness sets it
        self.tick_guard = None

    def description(self, base: RobotDescription) -> RobotDescription:
        """``base`` with the joint speeds the servos are set up to run at."""
        arm = {n: servo_limit(lim) for n, lim in base.arm.limits.items()}
        head = {base.head.pan.name: servo_limit(base.head.pan.limit),
                base.head.tilt.name: servo_limit(base.head.tilt.limit)}
        return base.with_arm_limits(arm).with_head_limits(head)

    def bus(self, clock: Clock) -> DynamixelBus:
        """The one bus both devices share, stamping on ``clock`` (the first one it was given)."""
        if self._bus is None:
            self._bus = DynamixelBus(self.settings.port, self.settings.baudrate, clock, self.timing,
                                     self.tick_guard)
        elif self._bus.clock is not clock:
            raise ValueError("the dynamixel arm and head share one bus and must share one clock")
        return self._bus

    def _spec(self, servo_id: int, joint: str, device: str, speed: float) -> ServoSpec:
        return ServoSpec(servo_id, joint, device, ct.velocity_units(speed),
                         ct.acceleration_units(speed / self.settings.accel_time))

    def create(self, kind: str, clock: Clock) -> Device:
        if kind not in self.devices:
            raise ValueError(f"the dynamixel driver has no device '{kind}'; it provides: "
                             f"{', '.join(sorted(self.devices))}")
        bus = self.bus(clock)
        s = self.settings
        if kind == "head":
            pan = self._spec(s.pan_id, "pan", "head", self.head_limits["pan"].max_velocity)
            tilt = self._spec(s.tilt_id, "tilt", "head", self.head_limits["tilt"].max_velocity)
            return DynamixelHead(clock, bus, pan, tilt, self.head_limits)
        joints = [self._spec(sid, name, "arm", self.arm_limits[name].max_velocity)
                  for sid, name in zip(s.arm_ids, self.robot.arm.names)]
        finger_speed = self.robot.arm.gripper.finger_speed / abs(self.gripper_map.metres_per_rad)
        gripper = self._spec(s.gripper_id, "gripper", "arm", finger_speed)
        return DynamixelArm(clock, bus, joints, self.arm_limits, gripper, self.gripper_map)

    def close(self) -> None:
        if self._bus is not None:
            self._bus.close()
