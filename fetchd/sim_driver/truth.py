"""Ground truth of the simulation, for tests and benchmarks only.

The robot's own logic never reads this: it sees the world only through the
driver interfaces (odometry, frames, joint states). Tests use it to measure
how far those readings are from the truth; over the socket it is the
``sim_truth`` method, present only when the sim driver is loaded.
"""

from __future__ import annotations

import math

import numpy as np
import pybullet as p

from ..description.kinematics import CAMERA_LINK, OPTICAL_IN_LINK
from .engine import Simulation


class GroundTruth:
    """Read-only access to true poses and contacts in a :class:`Simulation`."""

    def __init__(self, sim: Simulation) -> None:
        self.sim = sim

    def robot_pose(self) -> tuple[float, float, float]:
        """True (x, y, theta) of the base frame in the world."""
        return self.sim.robot_pose2d()

    def robot_world(self) -> np.ndarray:
        """True 4×4 world transform of the base frame."""
        return self.sim.robot_world()

    def camera_world(self) -> np.ndarray:
        """True 4×4 world transform of the camera's optical frame."""
        m = self.sim.link_world(CAMERA_LINK)
        m[:3, :3] = m[:3, :3] @ OPTICAL_IN_LINK
        return m

    def object_position(self, name: str) -> np.ndarray:
        """True position of an object's frame (the centre of its footprint's base)."""
        uid, _cls = self.sim.world.objects[name]
        return self.sim.body_pose(uid)[0]

    def object_center(self, name: str) -> np.ndarray:
        """Centre of an object's axis-aligned bounding box in the world."""
        uid, _cls = self.sim.world.objects[name]
        with self.sim.lock:
            lo, hi = p.getAABB(uid, physicsClientId=self.sim.cid)
        return (np.array(lo) + np.array(hi)) / 2

    def object_pose(self, name: str) -> np.ndarray:
        """True 4×4 world transform of an object's frame (origin: the centre of its footprint's base).

        For benchmarks that score a grasp against the truth: where the object
        is, which way it faces (its yaw is ``atan2(m[1, 0], m[0, 0])`` while it
        stands) and whether it rose — the same kind of transform as
        :meth:`robot_world`, so ``inv(robot_world()) @ object_pose(name)`` puts
        it in the base frame.
        """
        uid, _cls = self.sim.world.objects[name]
        pos, orn = self.sim.body_pose(uid)
        m = np.eye(4)
        m[:3, :3] = np.array(p.getMatrixFromQuaternion(orn.tolist())).reshape(3, 3)
        m[:3, 3] = pos
        return m

    def object_top(self, name: str) -> float:
        """World z of an object's highest point: the top of its collision shape's bounding box.

        What a top-down grasp's height is planned from (the palm must stay
        above it). pybullet pads the box by the collision margin, so this is a
        millimetre or two above the mesh's own top — on the safe side for a palm.
        """
        uid, _cls = self.sim.world.objects[name]
        with self.sim.lock:
            _lo, hi = p.getAABB(uid, physicsClientId=self.sim.cid)
        return float(hi[2])

    def held_by_gripper(self, name: str) -> bool:
        """True when the object touches both finger links: it is between the fingers, pinched.

        Unlike :meth:`held`, other contacts do not matter: an object pinched
        while still standing on the table counts, so a benchmark can tell "the
        fingers closed on it" from "it rose" (compare :meth:`object_pose`
        heights) and score each stage of a grasp.
        """
        sim = self.sim
        uid, _cls = sim.world.objects[name]
        fingers = {sim.links["finger_left"], sim.links["finger_right"]}
        with sim.lock:
            touched = {c[4] for c in p.getContactPoints(bodyA=uid, bodyB=sim.robot, physicsClientId=sim.cid)}
        return fingers <= touched

    def objects(self) -> list[dict]:
        out = []
        for name, (uid, cls) in self.sim.world.objects.items():
            x, y, z = self.sim.body_pose(uid)[0]
            out.append({"name": name, "class": cls, "x": float(x), "y": float(y), "z": float(z)})
        return out

    def people(self) -> list[dict]:
        return [{"name": person.name, "face": person.face, "x": person.x, "y": person.y}
                for person in self.sim.spec.people]

    def bins(self) -> list[dict]:
        """Each bin's centre and the centre of the tag on its +x face (what an approach aims at)."""
        out = []
        for b in self.sim.spec.bins:
            off = b.size[0] / 2
            out.append({"name": b.name, "tag_id": b.tag_id, "x": b.x, "y": b.y, "yaw": b.yaw, "size": list(b.size),
                        "tag_x": b.x + off * math.cos(b.yaw), "tag_y": b.y + off * math.sin(b.yaw)})
        return out

    def held(self) -> str | None:
        """The object touched by both fingers and by nothing else but the robot, if any."""
        sim = self.sim
        left, right = sim.links["finger_left"], sim.links["finger_right"]
        with sim.lock:
            for name, (uid, _cls) in sim.world.objects.items():
                contacts = p.getContactPoints(bodyA=uid, physicsClientId=sim.cid)
                fingers = {c[4] for c in contacts if c[2] == sim.robot}
                others = [c for c in contacts if c[2] != sim.robot]
                if left in fingers and right in fingers and not others:
                    return name
        return None

    def to_dict(self) -> dict:
        """The ``sim_truth`` socket result: robot {x, y, theta}, objects [...], held."""
        x, y, th = self.robot_pose()
        return {"robot": {"x": x, "y": y, "theta": th}, "objects": self.objects(), "held": self.held(),
                "people": self.people(), "bins": self.bins(), "time": self.sim.clock.now()}


def relative_pose(start: tuple[float, float, float], end: tuple[float, float, float]) -> tuple[float, float, float]:
    """``end`` expressed in the frame of ``start`` (to compare truth with odometry)."""
    dx, dy = end[0] - start[0], end[1] - start[1]
    c, s = math.cos(start[2]), math.sin(start[2])
    dth = (end[2] - start[2] + math.pi) % (2 * math.pi) - math.pi
    return (c * dx + s * dy, -s * dx + c * dy, dth)
