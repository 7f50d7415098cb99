"""Timestamped data types exchanged between drivers and the rest of fetchd.

Every reading carries the capture stamp on the daemon's injected clock, because
downstream code (pose buffers, occupancy mapping, detection localisation) must
pair each camera frame with the robot pose *at capture*, not the latest pose;
that pairing is what the original robot lacked.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


def wrap_angle(a: float) -> float:
    """An angle in [-π, π): the one convention odometry, pose lookups and drivers share."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


class HealthState(str, enum.Enum):
    """Coarse device health, ordered from good to bad."""

    OK = "ok"
    DEGRADED = "degraded"
    FAULT = "fault"

    @property
    def severity(self) -> int:
        return {"ok": 0, "degraded": 1, "fault": 2}[self.value]


class FaultCode(str, enum.Enum):
    """What kind of trouble a DEGRADED or FAULT health is, typed (never parsed from the reason).

    The safety layer uses it to decide how a latched fault may be cleared on
    ``reset_estop``: most faults can be positively re-checked by polling the
    device again (its data is fresh, finite, it answers), but a stall can only be
    disproved by commanding the device and watching it move (:attr:`needs_probe`).
    Drivers that do not say leave it at ``NONE``, which is treated as re-checkable.
    """

    NONE = "none"                  #: OK, or a driver that does not classify its trouble
    STALLED = "stalled"            #: commanded but not moving (a stuck wheel, a jammed servo)
    STALE = "stale"                #: the newest data is older than its budget (silent or late)
    NONFINITE = "nonfinite"        #: NaN/inf or malformed data
    DEVICE_ERROR = "device_error"  #: the device reported an error, or a call to it failed

    @property
    def needs_probe(self) -> bool:
        """True when only a commanded probe (move a little, watch the feedback) can clear it."""
        return self is FaultCode.STALLED


@dataclass(frozen=True)
class Health:
    """A device's health with a human-readable reason (empty when OK) and a typed ``code``."""

    state: HealthState
    reason: str = ""
    code: FaultCode = FaultCode.NONE

    @classmethod
    def ok(cls) -> "Health":
        return cls(HealthState.OK, "")

    def to_dict(self) -> dict:
        return {"state": self.state.value, "reason": self.reason, "code": self.code.value}


@dataclass(frozen=True)
class Intrinsics:
    """Pinhole intrinsics of a colour image (pixels); depth is registered to it."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    def matrix(self) -> np.ndarray:
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @classmethod
    def from_fov(cls, width: int, height: int, hfov_deg: float) -> "Intrinsics":
        """Square pixels, principal point at the centre, horizontal field of view given."""
        fx = (width / 2.0) / math.tan(math.radians(hfov_deg) / 2.0)
        return cls(width, height, fx, fx, (width - 1) / 2.0, (height - 1) / 2.0)


@dataclass(frozen=True)
class Pose2D:
    """A planar pose: position in metres, heading in radians (counter-clockwise from +x)."""

    x: float = 0.0
    y: float = 0.0
    theta: float = 0.0

    def to_dict(self) -> dict:
        return {"x": self.x, "y": self.y, "theta": self.theta}

    # SE(2) algebra: a pose is also the transform from its own frame to its parent's
    def compose(self, other: "Pose2D") -> "Pose2D":
        """``self ∘ other``: ``other`` (given in this pose's frame) expressed in the parent frame."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(self.x + c * other.x - s * other.y, self.y + s * other.x + c * other.y,
                      wrap_angle(self.theta + other.theta))

    def inverse(self) -> "Pose2D":
        """The transform back: ``p.compose(p.inverse())`` is the identity."""
        c, s = math.cos(self.theta), math.sin(self.theta)
        return Pose2D(-c * self.x - s * self.y, s * self.x - c * self.y, wrap_angle(-self.theta))

    def relative_to(self, base: "Pose2D") -> "Pose2D":
        """This pose in ``base``'s frame (``base.compose(result) == self``): an odometry delta."""
        return base.inverse().compose(self)


@dataclass(frozen=True)
class RGBDFrame:
    """One registered colour + depth capture.

    ``color`` is H×W×3 uint8 RGB; ``depth`` is H×W float32 metres registered to the
    colour image (NaN where unknown); ``camera_pose`` is the 4×4 transform from the
    camera optical frame (x right, y down, z forward) to the base frame at capture;
    ``stamp`` is the capture time on the daemon clock.
    """

    color: np.ndarray
    depth: np.ndarray
    intrinsics: Intrinsics
    camera_pose: np.ndarray
    stamp: float
    seq: int = 0

    def validate(self) -> None:
        """Raise ``ValueError`` unless the frame is well formed (drivers call this on garbage)."""
        h, w = self.intrinsics.height, self.intrinsics.width
        if self.color.shape != (h, w, 3) or self.color.dtype != np.uint8:
            raise ValueError(f"colour must be {h}x{w}x3 uint8, got {self.color.shape} {self.color.dtype}")
        if self.depth.shape != (h, w) or self.depth.dtype != np.float32:
            raise ValueError(f"depth must be {h}x{w} float32, got {self.depth.shape} {self.depth.dtype}")
        if self.camera_pose.shape != (4, 4) or not np.all(np.isfinite(self.camera_pose)):
            raise ValueError("camera_pose must be a finite 4x4 transform")
        if not math.isfinite(self.stamp):
            raise ValueError("stamp must be finite")
        finite = self.depth[np.isfinite(self.depth)]
        if finite.size and float(finite.min()) < 0.0:
            raise ValueError("depth must be non-negative metres (NaN where unknown)")


@dataclass(frozen=True)
class Odometry:
    """Base odometry: pose integrated from wheel motion, body-frame velocities, stamp."""

    pose: Pose2D
    linear: float
    angular: float
    stamp: float

    def to_dict(self) -> dict:
        return {**self.pose.to_dict(), "linear": self.linear, "angular": self.angular, "stamp": self.stamp}


@dataclass(frozen=True)
class JointState:
    """Positions (rad or m), velocities and efforts of named joints at ``stamp``."""

    names: tuple[str, ...]
    position: tuple[float, ...]
    velocity: tuple[float, ...] = ()
    effort: tuple[float, ...] = ()
    stamp: float = 0.0

    def as_dict(self) -> dict[str, float]:
        return dict(zip(self.names, self.position))

    def to_dict(self) -> dict:
        return {"names": list(self.names), "position": list(self.position),
                "velocity": list(self.velocity), "stamp": self.stamp}


@dataclass(frozen=True)
class GripperState:
    """Parallel-jaw gripper: measured aperture between the fingers (m), effort, stamp."""

    aperture: float
    effort: float = 0.0
    stamp: float = 0.0


@dataclass(frozen=True)
class JointLimit:
    """Position range (rad or m) and maximum speed (rad/s or m/s) of one joint."""

    lower: float
    upper: float
    max_velocity: float

    def contains(self, value: float) -> bool:
        return self.lower <= value <= self.upper


@dataclass(frozen=True)
class HeadState:
    """Pan and tilt angles (rad) at ``stamp``."""

    pan: float
    tilt: float
    stamp: float = 0.0
