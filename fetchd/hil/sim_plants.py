"""The emulators' far ends on the pybullet world: a WheelPlant on the sim base, a JointPlant on the sim joints.

Why cached, never live: the emulators call ``measure`` from their own threads
(the Dynamixel emulator's) or from inside a physics step (the ODrive emulator,
stepped by :mod:`.sim_wire`), and pybullet may only be touched under the
simulation's lock -- which the stepping thread holds while it waits for the
wire. A plant that queried pybullet there would deadlock the step it serves.
So each plant reads the joints it needs once per physics step, in a post-step
hook (already under the lock), and ``measure`` returns that copy: the state
at the end of the last step, which is what a servo or an encoder sampled
between steps would report. Commands go the other way through the sim
devices' own recorders (``set_velocity``, ``set_target``...), which only
store targets for their pre-step hooks and never touch pybullet either.

Units on the wire side are the emulators' (ODrive rev and rev/s in the
axis' sense; servo radians); the conversions use the same
:class:`~fetchd.drivers.can.odometry.WheelGeometry` and
:class:`~fetchd.drivers.dynamixel.arm.GripperMap` the drivers use, so the
round trip is exact.
"""

from __future__ import annotations

import math
import threading
from typing import Mapping

from ..drivers.can.odometry import WheelGeometry
from ..drivers.dynamixel.arm import GripperMap
from ..sim_driver.arm import SimArm
from ..sim_driver.base import WHEELS, SimBase
from ..sim_driver.head import SimHead
from .odrive_plant import WheelPlant

#: a servo or an ODrive holds its setpoint until told otherwise; the sim devices want a deadline
HOLD_FOR = 1.0e6
#: Present Current the emulated servos report per N·m (arm, head) or N (fingers) of effort: an
#: XM430's torque constant is about 1.6 N·m/A, so ~0.6 A per N·m; the fingers' force is geared down
AMPS_PER_NM = 0.6
AMPS_PER_FINGER_N = 0.05
ARM_JOINTS = ("waist", "shoulder", "elbow", "wrist_pitch", "wrist_roll")
FINGER_JOINTS = ("finger_left_joint", "finger_right_joint")


class SimWheelPlant(WheelPlant):
    """The sim base's two wheels behind ODrive axes ``nodes`` = (left, right)."""

    def __init__(self, base: SimBase, nodes: tuple[int, int], geometry: WheelGeometry) -> None:
        if nodes[0] == nodes[1]:
            raise ValueError(f"the left and right axes need different node ids, both are {nodes[0]}")
        self.base = base
        self.sim = base.sim
        self.nodes = (int(nodes[0]), int(nodes[1]))
        self.geometry = geometry
        self._lock = threading.Lock()
        self._setpoint = {n: 0.0 for n in self.nodes}
        self._measured = {n: (0.0, 0.0) for n in self.nodes}
        self._signs = {self.nodes[0]: geometry.left_sign, self.nodes[1]: geometry.right_sign}
        self._sample(self.sim.joint_states(WHEELS))
        self.sim.add_post_step(self._post_step)

    def _node(self, node_id: int) -> int:
        if node_id not in self._setpoint:
            raise KeyError(f"the sim base has no wheel behind node {node_id}; nodes: "
                           f"{self.nodes[0]} (left), {self.nodes[1]} (right)")
        return node_id

    def command(self, node_id: int, vel_rev_s: float) -> None:
        with self._lock:
            self._setpoint[self._node(node_id)] = float(vel_rev_s)
            left, right = self._setpoint[self.nodes[0]], self._setpoint[self.nodes[1]]
        linear, angular = self.geometry.twist(left, right)
        # the sim base ramps its wheels at a motor controller's acceleration, as the ODrive would
        self.base.set_velocity(linear, angular, self.base.clock.now() + HOLD_FOR)

    def measure(self, node_id: int) -> tuple[float, float]:
        with self._lock:
            return self._measured[self._node(node_id)]

    def _post_step(self, now: float) -> None:
        self._sample(self.sim.joint_states(WHEELS))

    def _sample(self, states) -> None:
        turn = 2.0 * math.pi
        with self._lock:
            for node, (angle, rate, _effort) in zip(self.nodes, states):
                sign = self._signs[node]
                self._measured[node] = (sign * angle / turn, sign * rate / turn)


class SimJointPlant:
    """The sim head (pan, tilt) and arm (five joints and the gripper) behind servo ids.

    ``ids`` maps each servo id to ``"pan"``, ``"tilt"``, an arm joint name or
    ``"gripper"``; the gripper servo's angle is the aperture through ``gripper``
    (the driver's own map). A servo whose torque is switched off holds where
    it is (the sim has no slack joints).
    """

    def __init__(self, head: SimHead, arm: SimArm, ids: Mapping[int, str], gripper: GripperMap) -> None:
        known = {"pan", "tilt", "gripper", *ARM_JOINTS}
        bad = {i: j for i, j in ids.items() if j not in known}
        if bad:
            raise ValueError(f"servo ids {bad} name no joint of the sim robot; joints: {', '.join(sorted(known))}")
        self.head, self.arm = head, arm
        self.sim = head.sim
        self.ids = dict(ids)
        self.gripper_map = gripper
        self._lock = threading.Lock()
        self._goals: dict[str, float] = {}
        self._measured: dict[str, tuple[float, float, float]] = {}
        self._names = ("head_pan", "head_tilt", *ARM_JOINTS, *FINGER_JOINTS)
        self._sample(self.sim.joint_states(self._names))
        self.sim.add_post_step(self._post_step)

    def _joint(self, servo_id: int) -> str:
        try:
            return self.ids[servo_id]
        except KeyError:
            raise KeyError(f"the sim plant has no joint for servo id {servo_id}; ids: "
                           f"{', '.join(map(str, sorted(self.ids)))}") from None

    def command(self, servo_id: int, goal_rad: float, profile_vel: float, profile_acc: float,
                torque_on: bool) -> None:
        joint = self._joint(servo_id)
        deadline = self.head.clock.now() + HOLD_FOR
        with self._lock:
            if not torque_on:
                self._goals.pop(joint, None)
            else:
                self._goals[joint] = float(goal_rad)
            goals = dict(self._goals)
        if not torque_on:
            (self.head if joint in ("pan", "tilt") else self.arm).stop()
            return
        if joint in ("pan", "tilt"):
            lim = self.head.limits
            pan = _clamp(goals.get("pan", self._position("pan")), lim["pan"])
            tilt = _clamp(goals.get("tilt", self._position("tilt")), lim["tilt"])
            self.head.set_target(pan, tilt, deadline)
        elif joint == "gripper":
            lo, hi = self.arm.gripper_range
            aperture = min(hi, max(lo, self.gripper_map.aperture_at(goal_rad)))
            self.arm.set_gripper(aperture, deadline)
        else:
            self.arm.set_joint_targets({joint: _clamp(goal_rad, self.arm.limits[joint])}, deadline)

    def measure(self, servo_id: int) -> tuple[float, float, float]:
        joint = self._joint(servo_id)
        with self._lock:
            return self._measured[joint]

    def _position(self, joint: str) -> float:
        with self._lock:
            return self._measured[joint][0]

    def _post_step(self, now: float) -> None:
        self._sample(self.sim.joint_states(self._names))

    def _sample(self, states) -> None:
        by_name = dict(zip(self._names, states))
        out = {"pan": _servo(by_name["head_pan"]), "tilt": _servo(by_name["head_tilt"])}
        for name in ARM_JOINTS:
            out[name] = _servo(by_name[name])
        (ql, vl, fl), (qr, vr, fr) = by_name[FINGER_JOINTS[0]], by_name[FINGER_JOINTS[1]]
        per_rad = self.gripper_map.metres_per_rad
        out["gripper"] = (self.gripper_map.angle(ql + qr), (vl + vr) / per_rad,
                          AMPS_PER_FINGER_N * (abs(fl) + abs(fr)) / 2.0)
        with self._lock:
            self._measured = out


def _servo(state: tuple[float, float, float]) -> tuple[float, float, float]:
    q, v, effort = state
    return float(q), float(v), AMPS_PER_NM * float(effort)


def _clamp(value: float, limit) -> float:
    return min(limit.upper, max(limit.lower, float(value)))
