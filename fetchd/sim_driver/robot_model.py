"""The simulated robot: a LoCoBot-class mobile manipulator, generated as a URDF.

The URDF is generated from the constants below instead of being shipped, so the
geometry the physics simulates and the geometry the drivers use for kinematics
(wheel radius and separation for odometry, the head chain for the camera pose)
come from one place and cannot drift apart.

* Base: a 0.35 m disc on two driven wheels (Kobuki-like: radius 0.035 m, 0.23 m
  apart) and two frictionless ball casters, driven by wheel velocity motors.
  The root link's frame lies on the floor midway between the wheels (ROS's
  ``base_footprint``), so the base frame of every reading is that frame.
* Head: pan (±90°) and tilt (−90° … +75°, negative looks down) on a mast, with
  a RealSense D435-like camera whose optical centre is 0.55 m above the floor
  when level.
* Arm: Interbotix WidowX 250 geometry and limits (waist, shoulder, elbow,
  wrist pitch, wrist roll; upper arm 0.25 m with 0.05 m offset, forearm 0.25 m,
  about 0.16 m from wrist to finger tips) with a parallel-jaw gripper of two
  prismatic fingers opening 30–74 mm. Everything moves through joint motors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..drivers.types import JointLimit

# --- base ---------------------------------------------------------------------
BASE_RADIUS = 0.175
BASE_HEIGHT = 0.09
BASE_CLEARANCE = 0.015
BASE_MASS = 6.0
WHEEL_RADIUS = 0.035
WHEEL_SEPARATION = 0.23
WHEEL_WIDTH = 0.02
WHEEL_MASS = 0.2
WHEEL_MAX_TORQUE = 6.0          # N·m per wheel motor
CASTER_RADIUS = 0.015
CASTER_X = 0.13
BASE_TOP = BASE_CLEARANCE + BASE_HEIGHT

# --- head ---------------------------------------------------------------------
MAST_XY = (-0.10, 0.0)
PAN_Z = 0.50                     # pan joint height above the floor
TILT_OFFSET = (0.0, 0.0, 0.03)   # tilt joint relative to the pan joint
CAMERA_OFFSET = (0.03, 0.0, 0.02)  # camera optical centre relative to the tilt joint
PAN_LIMIT = JointLimit(-math.pi / 2, math.pi / 2, 3.0)
TILT_LIMIT = JointLimit(-math.pi / 2, math.radians(75.0), 3.0)
HEAD_TORQUE = 3.0

# --- arm (Interbotix WidowX 250) ---------------------------------------------------
ARM_MOUNT = (0.06, 0.0, BASE_TOP)
ARM_JOINTS = ("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
ARM_LIMITS = {
    "waist": JointLimit(-math.pi, math.pi, math.pi),
    "shoulder": JointLimit(math.radians(-108), math.radians(114), math.pi),
    "elbow": JointLimit(math.radians(-123), math.radians(92), math.pi),
    "wrist_pitch": JointLimit(math.radians(-100), math.radians(123), math.pi),
    "wrist_roll": JointLimit(-math.pi, math.pi, math.pi),
}
ARM_TORQUES = {"waist": 10.0, "shoulder": 20.0, "elbow": 15.0, "wrist_pitch": 6.0, "wrist_roll": 3.0}
WAIST_Z = 0.072
SHOULDER_Z = 0.039
ELBOW_OFFSET = (0.05, 0.0, 0.25)
FOREARM = 0.25
WRIST_ROLL_X = 0.065
GRIPPER_PALM_X = 0.043
FINGER_LENGTH = 0.05
FINGER_THICK = 0.01
FINGER_HEIGHT = 0.022
GRIPPER_RANGE = (0.030, 0.074)   # aperture between the finger pads, metres
FINGER_FORCE = 15.0              # N per finger motor
FINGER_SPEED = 0.08              # m/s per finger
FINGER_FRICTION = 1.5
#: x of the finger pads' centre in the gripper link (the grasp point)
GRASP_POINT_X = GRIPPER_PALM_X + 0.012 + FINGER_LENGTH / 2

COLOURS = {
    "base": (0.15, 0.15, 0.17, 1.0),
    "wheel": (0.05, 0.05, 0.05, 1.0),
    "mast": (0.6, 0.6, 0.62, 1.0),
    "camera": (0.1, 0.1, 0.1, 1.0),
    "arm": (0.2, 0.2, 0.22, 1.0),
    "finger": (0.35, 0.35, 0.38, 1.0),
}


@dataclass(frozen=True)
class _Geom:
    kind: str                       # "box" | "cylinder" | "sphere"
    size: tuple[float, ...]         # box (x, y, z) full sizes; cylinder (radius, length); sphere (radius,)
    xyz: tuple[float, float, float] = (0.0, 0.0, 0.0)
    rpy: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def xml(self) -> str:
        if self.kind == "box":
            g = f'<box size="{self.size[0]} {self.size[1]} {self.size[2]}"/>'
        elif self.kind == "cylinder":
            g = f'<cylinder radius="{self.size[0]}" length="{self.size[1]}"/>'
        else:
            g = f'<sphere radius="{self.size[0]}"/>'
        o = f'<origin xyz="{_v(self.xyz)}" rpy="{_v(self.rpy)}"/>'
        return o + f"<geometry>{g}</geometry>"

    def inertia(self, mass: float) -> tuple[float, float, float]:
        if self.kind == "box":
            x, y, z = self.size
            return (mass * (y * y + z * z) / 12, mass * (x * x + z * z) / 12, mass * (x * x + y * y) / 12)
        if self.kind == "cylinder":
            r, h = self.size
            side = mass * (3 * r * r + h * h) / 12
            return (side, side, mass * r * r / 2)
        r = self.size[0]
        i = 2 * mass * r * r / 5
        return (i, i, i)


def _v(t) -> str:
    return " ".join(f"{float(a):.6g}" for a in t)


def _link(name: str, geom: _Geom | None, mass: float, colour: str, collide: bool = True,
          collision: _Geom | None = None) -> str:
    if geom is None:
        return (f'<link name="{name}"><inertial><mass value="{mass}"/>'
                f'<inertia ixx="1e-5" iyy="1e-5" izz="1e-5" ixy="0" ixz="0" iyz="0"/></inertial></link>')
    ixx, iyy, izz = (max(i, 1e-6) for i in geom.inertia(mass))
    rgba = _v(COLOURS[colour])
    parts = [f'<link name="{name}">',
             f'<inertial><origin xyz="{_v(geom.xyz)}" rpy="{_v(geom.rpy)}"/><mass value="{mass}"/>'
             f'<inertia ixx="{ixx:.6g}" iyy="{iyy:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/></inertial>',
             f'<visual>{geom.xml()}<material name="{colour}"><color rgba="{rgba}"/></material></visual>']
    if collide:
        parts.append(f"<collision>{(collision or geom).xml()}</collision>")
    parts.append("</link>")
    return "".join(parts)


def _joint(name: str, kind: str, parent: str, child: str, xyz, axis=(0, 0, 1), limit=None,
           effort=10.0, rpy=(0, 0, 0)) -> str:
    s = [f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>',
         f'<origin xyz="{_v(xyz)}" rpy="{_v(rpy)}"/>']
    if kind != "fixed":
        s.append(f'<axis xyz="{_v(axis)}"/>')
    if limit is not None:
        s.append(f'<limit lower="{limit.lower:.6g}" upper="{limit.upper:.6g}" effort="{effort}" '
                 f'velocity="{limit.max_velocity:.6g}"/>')
    elif kind == "continuous":
        s.append(f'<limit effort="{effort}" velocity="50"/>')
    s.append("</joint>")
    return "".join(s)


FINGER_LIMIT = JointLimit(GRIPPER_RANGE[0] / 2, GRIPPER_RANGE[1] / 2, FINGER_SPEED)


def urdf() -> str:
    """The robot's URDF text (deterministic: same constants, same text)."""
    half_pi = math.pi / 2
    L = []
    L.append('<?xml version="1.0"?><robot name="fetchd_locobot">')
    L.append(_link("base_link", _Geom("cylinder", (BASE_RADIUS, BASE_HEIGHT),
                                      (0, 0, BASE_CLEARANCE + BASE_HEIGHT / 2)), BASE_MASS, "base"))
    for side, y in (("left", WHEEL_SEPARATION / 2), ("right", -WHEEL_SEPARATION / 2)):
        # a sphere collides at exactly the wheel radius (a cylinder's contact margin makes the
        # rolling radius ~3% larger than drawn); it is drawn as the cylinder it stands for
        L.append(_link(f"wheel_{side}", _Geom("cylinder", (WHEEL_RADIUS, WHEEL_WIDTH), rpy=(half_pi, 0, 0)),
                       WHEEL_MASS, "wheel", collision=_Geom("sphere", (WHEEL_RADIUS,))))
        L.append(_joint(f"wheel_{side}_joint", "continuous", "base_link", f"wheel_{side}",
                        (0, y, WHEEL_RADIUS), axis=(0, 1, 0), effort=WHEEL_MAX_TORQUE))
    for name, x in (("caster_front", CASTER_X), ("caster_back", -CASTER_X)):
        L.append(_link(name, _Geom("sphere", (CASTER_RADIUS,)), 0.05, "wheel"))
        L.append(_joint(f"{name}_joint", "fixed", "base_link", name, (x, 0, CASTER_RADIUS)))
    # head
    mast_len = PAN_Z - BASE_TOP
    L.append(_link("mast", _Geom("box", (0.04, 0.04, mast_len), (0, 0, mast_len / 2)), 0.3, "mast"))
    L.append(_joint("mast_joint", "fixed", "base_link", "mast", (MAST_XY[0], MAST_XY[1], BASE_TOP)))
    L.append(_link("pan_link", _Geom("box", (0.04, 0.06, 0.02), (0, 0, 0.01)), 0.05, "mast"))
    L.append(_joint("head_pan", "revolute", "mast", "pan_link", (0, 0, mast_len), axis=(0, 0, 1),
                    limit=PAN_LIMIT, effort=HEAD_TORQUE))
    L.append(_link("tilt_link", _Geom("box", (0.03, 0.09, 0.025), (CAMERA_OFFSET[0] - 0.017, 0, CAMERA_OFFSET[2])),
                   0.07, "camera"))
    L.append(_joint("head_tilt", "revolute", "pan_link", "tilt_link", TILT_OFFSET, axis=(0, -1, 0),
                    limit=TILT_LIMIT, effort=HEAD_TORQUE))
    L.append(_link("camera_link", None, 0.001, "camera"))
    L.append(_joint("camera_joint", "fixed", "tilt_link", "camera_link", CAMERA_OFFSET))
    # arm
    L.append(_link("arm_base", _Geom("cylinder", (0.045, WAIST_Z), (0, 0, WAIST_Z / 2)), 0.4, "arm"))
    L.append(_joint("arm_mount", "fixed", "base_link", "arm_base", ARM_MOUNT))
    L.append(_link("shoulder_link", _Geom("box", (0.05, 0.06, SHOULDER_Z), (0, 0, SHOULDER_Z / 2)), 0.25, "arm"))
    L.append(_joint("waist", "revolute", "arm_base", "shoulder_link", (0, 0, WAIST_Z), axis=(0, 0, 1),
                    limit=ARM_LIMITS["waist"], effort=ARM_TORQUES["waist"]))
    ex, _, ez = ELBOW_OFFSET
    L.append(_link("upper_arm", _Geom("box", (0.03, 0.04, ez), (ex / 2, 0, ez / 2),
                                     (0, math.atan2(ex, ez), 0)), 0.3, "arm", collide=False))
    L.append(_joint("shoulder", "revolute", "shoulder_link", "upper_arm", (0, 0, SHOULDER_Z), axis=(0, 1, 0),
                    limit=ARM_LIMITS["shoulder"], effort=ARM_TORQUES["shoulder"]))
    L.append(_link("forearm", _Geom("box", (FOREARM, 0.035, 0.03), (FOREARM / 2, 0, 0)), 0.25, "arm"))
    L.append(_joint("elbow", "revolute", "upper_arm", "forearm", ELBOW_OFFSET, axis=(0, 1, 0),
                    limit=ARM_LIMITS["elbow"], effort=ARM_TORQUES["elbow"]))
    L.append(_link("wrist_link", _Geom("box", (WRIST_ROLL_X, 0.04, 0.03), (WRIST_ROLL_X / 2, 0, 0)), 0.1, "arm"))
    L.append(_joint("wrist_pitch", "revolute", "forearm", "wrist_link", (FOREARM, 0, 0), axis=(0, 1, 0),
                    limit=ARM_LIMITS["wrist_pitch"], effort=ARM_TORQUES["wrist_pitch"]))
    L.append(_link("gripper_link", _Geom("box", (GRIPPER_PALM_X, 0.09, 0.03), (GRIPPER_PALM_X / 2, 0, 0)),
                   0.12, "arm"))
    L.append(_joint("wrist_roll", "revolute", "wrist_link", "gripper_link", (WRIST_ROLL_X, 0, 0),
                    axis=(1, 0, 0), limit=ARM_LIMITS["wrist_roll"], effort=ARM_TORQUES["wrist_roll"]))
    fx = GRASP_POINT_X
    for side, sign in (("left", 1), ("right", -1)):
        L.append(_link(f"finger_{side}", _Geom("box", (FINGER_LENGTH, FINGER_THICK, FINGER_HEIGHT),
                                              (fx, sign * FINGER_THICK / 2, 0)), 0.03, "finger"))
        L.append(_joint(f"finger_{side}_joint", "prismatic", "gripper_link", f"finger_{side}", (0, 0, 0),
                        axis=(0, sign, 0), limit=FINGER_LIMIT, effort=FINGER_FORCE))
    L.append("</robot>")
    return "\n".join(L)


# --- kinematics the drivers use (from measured joint angles) --------------------------

#: rotation from the camera optical frame (x right, y down, z forward) to the camera link (x fwd, z up)
OPTICAL_IN_LINK = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def _rot_z(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _rot_y(a: float) -> np.ndarray:
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def _tf(r: np.ndarray, t) -> np.ndarray:
    m = np.eye(4)
    m[:3, :3] = r
    m[:3, 3] = t
    return m


def camera_in_base(pan: float, tilt: float) -> np.ndarray:
    """4×4 transform camera optical frame → base frame for measured head angles.

    The tilt axis is −y, so a positive tilt raises the camera's view (looks up),
    matching the fake driver's convention that negative tilt looks down.
    """
    t_pan = _tf(_rot_z(pan), (MAST_XY[0], MAST_XY[1], PAN_Z))
    t_tilt = _tf(_rot_y(-tilt), TILT_OFFSET)
    t_cam = _tf(OPTICAL_IN_LINK, CAMERA_OFFSET)
    return t_pan @ t_tilt @ t_cam


def camera_intrinsics(width: int, height: int):
    """D435-like colour intrinsics: fx = fy = 614 px at 640 px wide, scaled with width."""
    from ..drivers.types import Intrinsics
    f = 614.0 * width / 640.0
    return Intrinsics(width, height, f, f, (width - 1) / 2.0, (height - 1) / 2.0)
