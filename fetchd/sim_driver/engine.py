"""The simulation: one pybullet client holding the world and the robot.

:class:`Simulation` owns the pybullet connection, the generated assets, the
robot body, the camera's renderer (:mod:`.render_backend`; the EGL plugin
must be loaded before any body, and every GL-touching call runs on one
:class:`~.render_thread.RenderThread`) and the :class:`~.sim_clock.SimClock`. Devices register *pre-step*
hooks (apply motor commands, enforce command deadlines) and *post-step* hooks
(integrate odometry from the wheel encoders); the clock calls :meth:`_step`
once per physics step.

Thread safety: pybullet is not thread-safe, so every pybullet call in the
simulator is made while holding :attr:`Simulation.lock` (a re-entrant lock).
The clock takes it for each physics step; devices take it for each query,
command and render. Hooks run inside the step, already under the lock.
"""

from __future__ import annotations

import logging
import math
import shutil
import tempfile
import threading
import weakref
from pathlib import Path
from typing import Callable

import numpy as np
import pybullet as p

from ..description import DEFAULT, RobotDescription
from . import robot_model as rm
from .params import SimParams
from .render_backend import Renderer, renderer
from .render_thread import RenderThread
from .sim_clock import SimClock
from .world_build import BuiltWorld, WorldBuilder
from .world_spec import WorldSpec, make_world

log = logging.getLogger(__name__)

#: the arm's folded pose at start: compact and below the camera's view
REST_POSE = {"waist": 0.0, "shoulder": -1.85, "elbow": 1.55, "wrist_pitch": 0.8, "wrist_roll": 0.0}
SETTLE_STEPS = 120


class Simulation:
    """A pybullet world with the robot in it, stepped by its :class:`SimClock`."""

    def __init__(self, params: SimParams, spec: WorldSpec | None = None,
                 description: RobotDescription = DEFAULT) -> None:
        self.params = params
        #: the robot's geometry: the URDF is built from it and every device reads it
        self.description = description
        self.lock = threading.RLock()
        self._pre: list[Callable[[float], None]] = []
        self._post: list[Callable[[float], None]] = []
        self.rng = np.random.Generator(np.random.PCG64(params.seed + 7919))
        self.asset_dir = Path(tempfile.mkdtemp(prefix="fetchd-sim-"))
        # delete the generated assets even if nobody calls close() (a script that just exits)
        self._cleanup = weakref.finalize(self, shutil.rmtree, str(self.asset_dir), True)
        self.closed = False
        #: the camera's renderer (``sim.renderer``)
        self.renderer: Renderer = renderer(params.renderer)
        self._render_plugin: int | None = None
        #: where GL-touching calls run: the EGL context is bound to the thread that loaded the plugin
        self.render_thread = RenderThread(dedicated=self.renderer.name == "egl")
        mode = p.GUI if params.gui else p.DIRECT
        with self.lock:
            self.cid = self.render_thread.call(p.connect, mode)
            if self.cid < 0:
                self.render_thread.stop()
                raise RuntimeError("pybullet could not connect (GUI needs a display)")
            try:
                self.render_thread.call(self._setup, spec)   # the plugin sees each body's visuals load
            except BaseException:
                self.close()
                raise
        self.clock = SimClock(params.physics_hz, self.lock, self._step, pace_realtime=params.realtime)
        log.info("sim: world %s (seed %d), %d objects, %d people, %d bins; physics %.0f Hz%s",
                 self.spec.name, self.spec.seed, len(self.world.objects), len(self.world.people),
                 len(self.world.bins), params.physics_hz,
                 f"; FAULTS: {', '.join(params.faults_active)}" if params.faults_active else "")

    def _setup(self, spec: WorldSpec | None) -> None:
        cid = self.cid
        p.resetSimulation(physicsClientId=cid)
        self._render_plugin = self.renderer.attach(cid)   # before any body: the plugin sees bodies as they load
        p.setGravity(0, 0, -9.81, physicsClientId=cid)
        p.setTimeStep(1.0 / self.params.physics_hz, physicsClientId=cid)
        p.setPhysicsEngineParameter(deterministicOverlappingPairs=1, physicsClientId=cid)
        if self.params.gui:
            p.configureDebugVisualizer(p.COV_ENABLE_GUI, 0, physicsClientId=cid)
        prm = self.params
        self.spec = spec or make_world(prm.world, prm.seed, prm.tag_ids, trial_class=prm.trial_class,
                                       trial_surface=prm.trial_surface, trial_clutter=prm.trial_clutter)
        self.world: BuiltWorld = WorldBuilder(cid, self.asset_dir).build(self.spec)
        urdf_path = self.asset_dir / "fetchd_locobot.urdf"
        urdf_path.write_text(rm.urdf(self.description))
        x, y, th = self.spec.robot_start
        self.robot = p.loadURDF(str(urdf_path), (x, y, 0.0), p.getQuaternionFromEuler((0, 0, th)),
                                flags=p.URDF_USE_INERTIA_FROM_FILE, physicsClientId=cid)
        self.world.labels[self.robot] = ("robot", "")
        info = p.getDynamicsInfo(self.robot, -1, physicsClientId=cid)
        inertial = np.eye(4)
        inertial[:3, :3] = np.array(p.getMatrixFromQuaternion(info[4])).reshape(3, 3)
        inertial[:3, 3] = info[3]
        self._base_from_inertial = np.linalg.inv(inertial)
        self.joints: dict[str, int] = {}
        self.links: dict[str, int] = {}
        for j in range(p.getNumJoints(self.robot, physicsClientId=cid)):
            info = p.getJointInfo(self.robot, j, physicsClientId=cid)
            self.joints[info[1].decode()] = j
            self.links[info[12].decode()] = j
        for name in ("wheel_left_joint", "wheel_right_joint"):
            p.changeDynamics(self.robot, self.joints[name], lateralFriction=1.2, spinningFriction=0.0,
                             rollingFriction=0.0, physicsClientId=cid)
        for name in ("caster_front", "caster_back"):
            p.changeDynamics(self.robot, self.links[name], lateralFriction=0.0, spinningFriction=0.0,
                             rollingFriction=0.0, physicsClientId=cid)
        for name in ("finger_left", "finger_right"):
            p.changeDynamics(self.robot, self.links[name], lateralFriction=rm.FINGER_FRICTION,
                             spinningFriction=0.01, frictionAnchor=1, physicsClientId=cid)
        finger_open = self.description.arm.gripper.finger_limit.upper
        initial = dict(REST_POSE, finger_left_joint=finger_open, finger_right_joint=finger_open,
                       head_pan=0.0, head_tilt=0.0)
        for name, q in initial.items():
            p.resetJointState(self.robot, self.joints[name], q, physicsClientId=cid)
        for name in ("wheel_left_joint", "wheel_right_joint"):   # parked: wheels hold their angle
            p.setJointMotorControl2(self.robot, self.joints[name], p.POSITION_CONTROL, targetPosition=0.0,
                                    positionGain=1.0, force=rm.WHEEL_MAX_TORQUE, physicsClientId=cid)
        for name, q in initial.items():
            self.position_motor(name, q)
        for _ in range(SETTLE_STEPS):   # let objects settle before time starts; not sim time
            p.stepSimulation(physicsClientId=cid)

    # -- motors (callers hold the lock) ------------------------------------------------------
    def position_motor(self, joint: str, target: float, force: float | None = None) -> None:
        """Drive a joint to ``target`` through its position motor at its speed and force limits.

        ``force`` overrides the joint's force limit for this command (the gripper's
        linkage shares the grip between the fingers, see :mod:`.linkage`).
        """
        limit, default_force = _joint_limit_force(self.description, joint)
        force = default_force if force is None else force
        p.setJointMotorControl2(self.robot, self.joints[joint], p.POSITION_CONTROL, targetPosition=target,
                                maxVelocity=limit.max_velocity, force=force, positionGain=0.3,
                                velocityGain=1.0, physicsClientId=self.cid)

    def joint_states(self, names) -> list[tuple[float, float, float]]:
        """(position, velocity, applied effort) of the named joints."""
        with self.lock:
            states = p.getJointStates(self.robot, [self.joints[n] for n in names], physicsClientId=self.cid)
        return [(s[0], s[1], s[3]) for s in states]

    # -- stepping ----------------------------------------------------------------------------
    def add_pre_step(self, fn: Callable[[float], None]) -> None:
        self._pre.append(fn)

    def add_post_step(self, fn: Callable[[float], None]) -> None:
        self._post.append(fn)

    def _step(self) -> None:
        """One physics step; called by the clock with the lock held."""
        now = self.clock.now()
        for fn in self._pre:
            fn(now)
        p.stepSimulation(physicsClientId=self.cid)
        after = now + self.clock.dt
        for fn in self._post:
            fn(after)

    # -- poses -------------------------------------------------------------------------------
    def body_pose(self, uid: int) -> tuple[np.ndarray, np.ndarray]:
        with self.lock:
            pos, orn = p.getBasePositionAndOrientation(uid, physicsClientId=self.cid)
        return np.array(pos), np.array(orn)

    def robot_pose2d(self) -> tuple[float, float, float]:
        m = self.robot_world()
        return float(m[0, 3]), float(m[1, 3]), float(math.atan2(m[1, 0], m[0, 0]))

    def link_world(self, link: str) -> np.ndarray:
        """4×4 world transform of a robot link's frame (ground truth)."""
        with self.lock:
            st = p.getLinkState(self.robot, self.links[link], computeForwardKinematics=True,
                                physicsClientId=self.cid)
        m = np.eye(4)
        m[:3, :3] = np.array(p.getMatrixFromQuaternion(st[5])).reshape(3, 3)
        m[:3, 3] = st[4]
        return m

    def robot_world(self) -> np.ndarray:
        """4×4 world transform of the base frame (ground truth).

        pybullet reports a body's *inertial* frame; the base frame (the URDF root
        link's frame, on the floor between the wheels) is offset from it.
        """
        pos, orn = self.body_pose(self.robot)
        com = np.eye(4)
        com[:3, :3] = np.array(p.getMatrixFromQuaternion(orn)).reshape(3, 3)
        com[:3, 3] = pos
        return com @ self._base_from_inertial

    def close(self) -> None:
        """Disconnect pybullet and delete the generated assets; idempotent."""
        with self.lock:
            if self.closed:
                return
            self.closed = True
            clock = getattr(self, "clock", None)
            if clock is not None:
                clock.close()
            try:
                self.render_thread.call(self._disconnect)
            except Exception:  # already gone (e.g. the GUI window was closed)
                log.debug("sim: pybullet client %s already disconnected", self.cid)
            finally:
                self.render_thread.stop()
        self._cleanup()

    def _disconnect(self) -> None:
        Renderer.detach(self.cid, self._render_plugin)
        p.disconnect(physicsClientId=self.cid)


def _joint_limit_force(description: RobotDescription, joint: str):
    arm, head = description.arm, description.head
    if joint in arm.limits:
        return arm.limits[joint], rm.ARM_TORQUES[joint]
    if joint == "head_pan":
        return head.pan.limit, rm.HEAD_TORQUE
    if joint == "head_tilt":
        return head.tilt.limit, rm.HEAD_TORQUE
    if joint in ("finger_left_joint", "finger_right_joint"):
        return arm.gripper.finger_limit, rm.FINGER_FORCE
    raise KeyError(f"no position motor for joint {joint!r}")

