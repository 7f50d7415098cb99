"""``HilProvider``: the ``hil`` driver -- the three real drivers against the pybullet world over emulated wires.

What it builds, once, on first use:

* the simulation (a :class:`~fetchd.sim_driver.SimProvider` of the same
  config) and its four devices, opened as the *far ends* of the wires;
* **base**: the ``can`` driver (:class:`~fetchd.drivers.can.provider.CanProvider`)
  on a CAN wire to an :class:`~.odrive_emulator.OdriveEmulator` whose wheels
  are the sim base's (:class:`~.sim_plants.SimWheelPlant`). The wire is
  ``[can] interface/channel``: with the robot's defaults (``socketcan`` on
  ``can0``) an in-process ``virtual`` channel of its own; anything else as
  given -- ``virtual`` with a name, ``udp_multicast`` (a group; another
  process may listen or take part), ``socketcan`` on a ``vcan``;
* **head and arm**: the ``dynamixel`` driver on a pseudo-terminal to a
  :class:`~.dynamixel_emulator.DynamixelEmulator` whose servos are the sim
  joints (:class:`~.sim_plants.SimJointPlant`); the driver opens a symlink to
  the pty so the U2D2 can be pulled and plugged back (:mod:`.wires`);
* **camera**: the ``realsense`` driver on a librealsense software device
  (:class:`~.realsense_emulator.RealSenseEmulator`) fed by the sim camera
  (:class:`~.sim_source.SimFrameSource`), ``[realsense]`` width, height and
  fps forced to the sim camera's.

The clock is the simulation's lockstep clock (``clock()``), so the whole
daemon runs in lockstep with physics, as fast as the CPU allows (or paced
with ``sim.realtime``); every physics step is also a wire step
(:mod:`.sim_wire`), which keeps the ODrive's watchdog, the heartbeats and the
servo reads in sim time whatever the host's load. Only the wires' far ends
are simulated: every byte the drivers send and parse is real.

Socket methods (admin): ``sim_truth`` (the world's ground truth),
``hil_fault`` (inject, clear or list the wire faults of :mod:`.faults`) and
``hil_wire`` (the CAN frames the ODrive emulator took, every wire's counters).
"""

from __future__ import annotations

import logging
import math
import os
import shutil
import tempfile
import threading
from dataclasses import replace
from typing import Any, Callable, Mapping

from .. import config as config_mod
from .. import settings
from ..clock import Clock
from ..drivers.can.odometry import WheelGeometry
from ..drivers.can.provider import CanProvider
from ..drivers.dynamixel.arm import GripperMap
from ..drivers.dynamixel.provider import DynamixelProvider, dynamixel_settings
from ..drivers.interfaces import Device
from ..drivers.realsense.provider import fixed_mount_pose
from ..drivers.registry import DriverProvider
from ..errors import DriverError, DriverUnavailable
from ..sim_driver.provider import SimProvider
from ..sim_driver.robot_model import ARM_ACCEL
from .can_wire import WireError, open_bus
from .dynamixel_emulator import DynamixelEmulator
from .lockstep_camera import LockstepRealSenseCamera
from .odrive_axis import AxisConfig
from .odrive_emulator import OdriveEmulator
from .odrive_lockstep import WireLockstepClock
from .realsense_emulator import EmulatorSpec, RealSenseEmulator
from .sim_plants import SimJointPlant, SimWheelPlant
from .sim_source import FrameHandover, SimFrameSource
from .sim_wire import SimWireSync
from .wires import ABSENT_JOINT, HilWires

log = logging.getLogger(__name__)

#: the robot's CAN wire (the [can] defaults): never the harness's, which then uses a private virtual one
ROBOT_WIRE = ("socketcan", "can0")
#: how often the serial bus's I/O thread ticks on its own (wall clock): practically never
SELF_PACE_HZ = 1e-3
#: the least reply budget, s, of the serial bus in the harness (see _build_all)
REPLY_FLOOR = 0.5
#: the emulated camera's serial when [realsense] names none
DEFAULT_SERIAL = "HIL0001"


def can_wire(can_settings: Any) -> tuple[str, str]:
    """The (interface, channel) the harness's CAN wire runs on (see the module doc)."""
    interface, channel = can_settings.interface, can_settings.channel
    if (interface, channel) == ROBOT_WIRE:
        return "virtual", f"fetchd-hil-{os.getpid()}-{id(can_settings):x}"
    return interface, channel


class HilProvider(DriverProvider):
    """Builds the real ``realsense``, ``can`` and ``dynamixel`` devices on emulated wires to one sim world."""

    devices = frozenset({"camera", "base", "head", "arm"})

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        self.sim_provider = SimProvider(config)
        self._lock = threading.RLock()
        self._built = False
        self._closed = False
        self._dir: str | None = None
        self.far: dict[str, Device] = {}
        self.created: dict[str, Device] = {}

    # -- building -----------------------------------------------------------------------------

    @property
    def sim(self):
        return self.sim_provider.sim

    def clock(self) -> Clock:
        self._build()
        return self.sim.clock

    def _build(self) -> None:
        with self._lock:
            if self._built:
                return
            if self._closed:
                raise DriverUnavailable("driver 'hil' is closed")
            try:
                self._build_all()
            except BaseException:
                self._teardown()
                raise
            self._built = True

    def _build_all(self) -> None:
        sim = self.sim
        clock = sim.clock
        for kind in ("base", "head", "arm", "camera"):
            device = self.sim_provider.create(kind, clock)
            device.open()
            self.far[kind] = device
        self._dir = tempfile.mkdtemp(prefix="fetchd-hil-")
        cfg = config_mod.merge(config_mod.defaults(), dict(self.config), "hil driver")
        robot = self.sim_provider.robot

        # base: the can driver, an ODrive emulator, the sim wheels
        can_s = settings.section(cfg.get("can", {}) or {}, "can")
        interface, channel = can_wire(can_s)
        nodes = (can_s.left_node, can_s.right_node)
        geometry = WheelGeometry(robot.base.wheel_radius, robot.base.wheel_separation,
                                 can_s.left_sign, can_s.right_sign)
        wire_clock = WireLockstepClock(clock.now(), clock.dt)
        try:
            emulator_bus = open_bus(interface, channel, can_s.bitrate)
        except WireError as exc:
            raise DriverUnavailable(f"driver 'hil': {exc}") from exc
        self.odrive = OdriveEmulator(emulator_bus, nodes, SimWheelPlant(self.far["base"], nodes, geometry),
                                     wire_clock, config=AxisConfig(watchdog_timeout=can_s.watchdog_timeout),
                                     firmware=can_s.firmware)
        self.can_wire = (interface, channel)
        self.can = CanProvider(cfg, open_bus=_driver_bus(interface, channel, can_s.bitrate))

        # head and arm: the dynamixel driver on a pty to an emulator of the sim joints
        dxl_s = dynamixel_settings(cfg)
        gripper = GripperMap(math.radians(dxl_s.gripper_closed_deg), math.radians(dxl_s.gripper_open_deg),
                             robot.arm.gripper.aperture)
        ids = {sid: name for sid, name in zip(dxl_s.arm_ids, robot.arm.names)}
        ids.update({dxl_s.gripper_id: "gripper", dxl_s.pan_id: "pan", dxl_s.tilt_id: "tilt"})
        joint_plant = SimJointPlant(self.far["head"], self.far["arm"], ids, gripper)
        seed = self.sim_provider.params.seed

        def make_serial() -> DynamixelEmulator:
            return DynamixelEmulator(tuple(ids), joint_plant, seed=seed).start()

        port_link = os.path.join(self._dir, "ttyDXL")
        absent = next(sid for sid, name in ids.items() if name == ABSENT_JOINT)

        # camera: the realsense driver on a software device fed by the sim camera
        handover = FrameHandover(clock)
        self.source = SimFrameSource(self.far["camera"], handover)
        rs_cfg = dict(cfg.get("realsense", {}) or {})
        serial = rs_cfg.get("serial") or DEFAULT_SERIAL
        rs_cfg.update(serial=serial, width=self.source.intrinsics.width,
                      height=self.source.intrinsics.height, fps=self.source.fps)
        self.rs_settings = settings.section(rs_cfg, "realsense")
        self.handover = handover
        realsense = RealSenseEmulator(self.source, EmulatorSpec(serial=serial))
        self.wires = HilWires(clock, self.odrive, nodes, make_serial, port_link, realsense, absent)
        self._camera_pose = fixed_mount_pose(cfg)

        dxl_cfg = dict(cfg)
        dxl_cfg["dynamixel"] = {**dict(cfg.get("dynamixel", {}) or {}), "port": port_link,
                                "accel_time": harness_accel_time(dxl_s.accel_time, robot)}
        self.dxl = DynamixelProvider(dxl_cfg)
        # the bus ticks when sim time says (SimWireSync), not on the wall clock: a tick of its own
        # would race the world's renders and perception for the GIL, which the emulator's replies
        # share in this process (a real servo does not), and miss its reply timeout
        # and a reply may take longer than a U2D2's: the emulator answers from this process, which a
        # loaded host deschedules for tens of ms at a time (a servo's own MCU is never descheduled)
        self.dxl.timing = replace(self.dxl.timing, rate_hz=SELF_PACE_HZ,
                                  reply_timeout=max(self.dxl.timing.reply_timeout, REPLY_FLOOR))
        self.sync = SimWireSync(wire_clock, dxl_s.rate_hz)
        self.dxl.tick_guard = self.sync.tick_guard
        self.sync.attach_can(self.odrive, lambda: list(self.can.created))
        self.sync.attach_serial(self.dxl.bus(clock), sim.lock)
        sim.add_pre_step(self.sync.pre_step)
        log.info("hil driver: CAN %s %r (nodes %d, %d), serial %s -> %s, RealSense %s %dx%d @ %d fps",
                 interface, channel, *nodes, port_link, self.wires.serial.port, serial,
                 self.rs_settings.width, self.rs_settings.height, self.rs_settings.fps)

    # -- devices ------------------------------------------------------------------------------

    def create(self, kind: str, clock: Clock) -> Device:
        if kind not in self.devices:
            raise DriverUnavailable(f"driver 'hil' cannot provide a {kind}; it provides: "
                                    f"{', '.join(sorted(self.devices))}")
        self._build()
        if clock is not self.sim.clock:
            raise DriverUnavailable(
                "driver 'hil' runs on the simulator's lockstep clock; every device must be built with "
                "HilProvider.clock() (the daemon does this when [drivers] choose 'hil')")
        with self._lock:
            if kind in self.created:
                return self.created[kind]
            if kind == "base":
                device = self.can.create("base", clock)
            elif kind == "camera":
                device = LockstepRealSenseCamera(clock, self.rs_settings, self.wires.realsense.context,
                                                 self._camera_pose, handover=self.handover)
            else:
                device = self.dxl.create(kind, clock)
            self.created[kind] = device
            return device

    def groundtruth_detector(self, conf_threshold: float = 0.25):
        """``perception.detector = "sim_groundtruth"`` over the wire: boxes from the world's truth."""
        from .groundtruth import HilGroundTruthDetector
        self._build()
        return HilGroundTruthDetector(self.source, conf_threshold)

    def description(self, base):
        return self.dxl.description(base) if self._built else base

    @property
    def truth(self):
        return self.sim_provider.truth

    def known_faces(self) -> dict[str, Any]:
        return self.sim_provider.known_faces()

    def rpc_methods(self) -> dict[str, Callable[[dict], Any]]:
        self._build()
        return {"sim_truth": self.sim_provider.rpc_methods()["sim_truth"],
                "hil_fault": self.wires.rpc_fault, "hil_wire": self._rpc_wire}

    def _rpc_wire(self, params: dict | None = None) -> dict:
        out = self.wires.rpc_wire(params)
        out["can"]["wire"] = {"interface": self.can_wire[0], "channel": self.can_wire[1]}
        base = self.created.get("base")
        if base is not None:
            out["can"]["driver"] = base.wire_stats()
        bus = self.dxl.bus(self.sim.clock)
        out["serial"]["driver"] = dict(vars(bus.stats))
        out["joints"] = self._joints()
        out["sync"] = {"serial_syncs": self.sync.serial_syncs, "serial_unsettled": self.sync.serial_unsettled,
                       "can_unsettled_steps": self.sync.wire_clock.unsettled_steps,
                       "dropped_frame_holds": self.handover.dropped_holds}
        return out

    def _joints(self) -> dict:
        """The head and arm as the drivers measure them (over the wire) and as the sim has them."""
        out: dict[str, dict] = {"driver": {}, "truth": {}}
        for side, devices in (("driver", self.created), ("truth", self.far)):
            head, arm = devices.get("head"), devices.get("arm")
            try:
                if head is not None:
                    st = head.state()
                    out[side].update(pan=st.pan, tilt=st.tilt)
                if arm is not None:
                    js = arm.joint_state()
                    out[side].update(zip(js.names, js.position))
                    out[side]["aperture"] = arm.gripper().aperture
            except DriverError as exc:
                out[side]["error"] = str(exc)
        return out

    # -- closing ------------------------------------------------------------------------------

    def close(self) -> None:
        with self._lock:
            self._closed = True
            self._teardown()

    def _teardown(self) -> None:
        """Release whatever was built, each part on its own (closing never raises)."""
        steps = []
        if hasattr(self, "dxl"):
            steps.append(self.dxl.close)
        if hasattr(self, "source"):
            steps.append(self.source.close)
        if hasattr(self, "wires"):
            steps.append(self.wires.close)
        if hasattr(self, "odrive"):
            steps.append(self.odrive.close)
        for device in self.far.values():
            steps.append(device.close)
        steps.append(self.sim_provider.close)
        if hasattr(self, "wires"):
            # after the world: the RealSense pump may be inside a sim camera read, waiting for sim
            # time that nobody steps any more (a rig whose pacer is still alive); a closed clock
            # ends that wait, so the pump's thread joins at once instead of after its 5 s timeout
            steps.append(self.wires.realsense.close)
        for step in steps:
            try:
                step()
            except Exception:
                log.exception("hil driver: closing failed")
        if self._dir is not None:
            shutil.rmtree(self._dir, ignore_errors=True)
            self._dir = None


def harness_accel_time(configured: float, robot) -> float:
    """``[dynamixel] accel_time`` for servos whose far end is the sim arm: no shorter than it can do.

    The driver writes each servo's Profile Acceleration as its top speed over
    ``accel_time``, and a stop brakes to rest at that rate
    (:meth:`~fetchd.drivers.dynamixel.servo.ServoState.hold`). The sim arm
    behind the emulated servos accelerates and brakes at most at
    :data:`~fetchd.sim_driver.robot_model.ARM_ACCEL` whatever the register
    says, so a shorter ``accel_time`` promises a braking distance the joint
    cannot keep: it overshoots the stop and swings back. As on a robot, the
    harness configures the servos to what the arm can do.
    """
    fastest = max(lim.max_velocity for lim in robot.arm.limits.values())
    return max(float(configured), fastest / ARM_ACCEL)


def _driver_bus(interface: str, channel: str, bitrate: int):
    """The ``can`` driver's bus opener on the harness's wire; a wire that will not open is a DriverError."""
    def opener():
        try:
            return open_bus(interface, channel, bitrate)
        except WireError as exc:
            raise DriverError(f"can base: {exc}") from exc
    return opener
