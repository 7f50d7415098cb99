"""The ``fake`` driver: kinematic devices with fault injection, for tests and dry runs.

Exports :class:`FakeProvider` (registered in :data:`fetchd.drivers.registry.BUILTIN`
as ``"fake"``) and the device classes, which can also be built directly with a
clock and an optional :class:`FaultPlan`.
"""

from .actuator import Thresholds
from .arm import ARM_LIMITS, GRIPPER_RANGE, JOINT_NAMES, FakeArm
from .base import FakeBase
from .camera import FakeCamera
from .faults import FaultPlan, FaultSchedule
from .head import HEAD_LIMITS, FakeHead
from .provider import FakeProvider, fake_settings

__all__ = ["FakeProvider", "FakeCamera", "FakeBase", "FakeHead", "FakeArm", "FaultPlan",
           "FaultSchedule", "Thresholds", "ARM_LIMITS", "HEAD_LIMITS", "JOINT_NAMES",
           "GRIPPER_RANGE", "fake_settings"]
