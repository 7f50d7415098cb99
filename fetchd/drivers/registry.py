"""Driver registry: built-in driver names plus the ``fetchd.drivers`` entry-point group.

A *driver* here is a provider class that can build one or more device kinds
(the ``sim`` driver builds all four; a camera driver would build only a camera).
Config picks a driver per device by name; the registry resolves the name,
imports its module lazily and turns a missing optional dependency into an error
that names the driver and the extra to install (the python-can habit: one
small ABC, one folder per backend, a table merged with entry points).

A third party adds a driver without touching fetchd::

    [project.entry-points."fetchd.drivers"]
    mybase = "mypkg.driver:MyProvider"
"""

from __future__ import annotations

import importlib
import logging
from abc import ABC, abstractmethod
from dataclasses import dataclass
from importlib import metadata
from typing import Any, Callable, Mapping

from ..clock import Clock
from ..description import RobotDescription
from ..description import from_config as description_from_config
from ..errors import DriverUnavailable
from .interfaces import DEVICE_KINDS, INTERFACES, Device

ENTRY_POINT_GROUP = "fetchd.drivers"

log = logging.getLogger(__name__)


class DriverProvider(ABC):
    """Builds devices of one driver family from the daemon's validated config.

    ``config`` is the whole effective config (a nested dict); a provider reads its
    own section. One provider instance is shared by all devices that name it, so
    a simulator can build one world behind all four interfaces.
    """

    #: which device kinds this driver can build
    devices: frozenset[str] = frozenset()

    def __init__(self, config: Mapping[str, Any]) -> None:
        self.config = config

    def clock(self) -> Clock | None:
        """A clock this driver imposes (a simulator's lockstep clock), or None."""
        return None

    @abstractmethod
    def create(self, kind: str, clock: Clock) -> Device:
        """Build (not open) the device of ``kind``."""

    def description(self, base: RobotDescription) -> RobotDescription:
        """The robot as this driver knows it: ``base`` refined by what its devices report.

        ``base`` is the description config names, already refined by the drivers
        before this one. A real arm driver returns it with the limits its servos
        report (``base.with_arm_limits(...)``); a driver with nothing to add
        returns ``base`` unchanged. Called after ``open()`` as well as before,
        so a driver may answer from what it has read off its devices.
        """
        return base

    def rpc_methods(self) -> dict[str, Callable[[dict], Any]]:
        """Extra socket methods this driver offers (e.g. the simulator's ``sim_truth``)."""
        return {}

    def known_faces(self) -> dict[str, Any]:
        """Photos (name -> RGB array) of the people a simulated world holds, to enrol by default.

        A simulator knows who lives in its world; a real driver returns nothing,
        which is this default.
        """
        return {}

    def close(self) -> None:
        """Release resources shared by this provider's devices (after they are closed)."""
        return None


@dataclass(frozen=True)
class BuiltinDriver:
    """A built-in driver: where its provider lives and which extra brings its dependencies."""

    target: str                 # "module:Class"
    extra: str | None           # pip extra that installs its dependencies, if any
    requires: tuple[str, ...]   # top-level modules it imports
    summary: str


BUILTIN: dict[str, BuiltinDriver] = {
    "fake": BuiltinDriver("fetchd.drivers.fake:FakeProvider", None, (),
                          "kinematic fake devices with fault injection (tests, no hardware)"),
    "sim": BuiltinDriver("fetchd.sim_driver:SimProvider", "sim", ("pybullet",),
                         "pybullet simulation of a LoCoBot-class robot in a generated home"),
    "realsense": BuiltinDriver("fetchd.drivers.realsense.provider:RealSenseProvider", "realsense",
                               ("pyrealsense2",), "Intel RealSense D400 RGB-D camera (pyrealsense2)"),
    "can": BuiltinDriver("fetchd.drivers.can.provider:CanProvider", "can", ("can", "cantools", "odrive_can"),
                         "differential base on two ODrive axes, CANSimple over python-can"),
    "dynamixel": BuiltinDriver("fetchd.drivers.dynamixel.provider:DynamixelProvider", "dynamixel",
                               ("dynamixel_sdk", "serial"),
                               "Dynamixel X-series arm and pan/tilt head, Protocol 2.0 over serial"),
    "hil": BuiltinDriver("fetchd.hil.provider:HilProvider", "hil",
                         ("pybullet", "pyrealsense2", "can", "cantools", "dynamixel_sdk", "serial"),
                         "the real drivers against the simulator through emulated devices on virtual wires"),
}


def available() -> dict[str, str]:
    """All known driver names with a one-line summary (built-ins and entry points)."""
    names = {name: d.summary for name, d in BUILTIN.items()}
    for ep in _entry_points():
        names.setdefault(ep.name, f"plug-in {ep.value}")
    return names


def _entry_points():
    try:
        return list(metadata.entry_points(group=ENTRY_POINT_GROUP))
    except Exception:  # a broken installed distribution must not stop the daemon
        return []


def load_provider_class(name: str) -> type[DriverProvider]:
    """Resolve a driver name to its provider class, with errors a user can act on."""
    if name in BUILTIN:
        spec = BUILTIN[name]
        module_name, _, attr = spec.target.partition(":")
        try:
            module = importlib.import_module(module_name)
        except ModuleNotFoundError as exc:
            missing = (exc.name or "").split(".")[0]
            if missing in spec.requires:
                how = (f"pip install 'fetchd[{spec.extra}]'" if spec.extra
                       else f"pip install {missing}")
                raise DriverUnavailable(
                    f"driver '{name}' needs the Python module '{missing}', which is not "
                    f"installed; install it with: {how}") from exc
            if exc.name and exc.name.startswith(module_name):
                raise DriverUnavailable(
                    f"driver '{name}' is not available in this build of fetchd "
                    f"(module {module_name} is missing)") from exc
            raise
        return getattr(module, attr)
    for ep in _entry_points():
        if ep.name == name:
            try:
                cls = ep.load()
            except ModuleNotFoundError as exc:
                dist = getattr(ep, "dist", None)
                owner = f" (from {dist.name})" if dist is not None else ""
                raise DriverUnavailable(
                    f"driver '{name}'{owner} cannot load: module '{exc.name}' is not "
                    f"installed") from exc
            if not (isinstance(cls, type) and issubclass(cls, DriverProvider)):
                raise DriverUnavailable(
                    f"driver '{name}' entry point {ep.value} is not a DriverProvider subclass")
            return cls
    raise DriverUnavailable(
        f"unknown driver '{name}'; known drivers: {', '.join(sorted(available()))}")


def driver_choice(config: Mapping[str, Any]) -> dict[str, str]:
    """Which driver name each device kind uses: the per-device key, else ``default``."""
    section = config["drivers"]
    return {kind: (section.get(kind) or section["default"]) for kind in DEVICE_KINDS}


class DriverSet:
    """Providers and devices resolved from config; the daemon opens and closes them as one."""

    def __init__(self, config: Mapping[str, Any], clock: Clock | None = None) -> None:
        self.choice = driver_choice(config)
        self._base_description = description_from_config(config)
        self.providers: dict[str, DriverProvider] = {}
        for kind, name in self.choice.items():
            if name not in self.providers:
                cls = load_provider_class(name)
                if kind not in cls.devices:
                    raise DriverUnavailable(
                        f"driver '{name}' cannot provide a {kind}; it provides: "
                        f"{', '.join(sorted(cls.devices)) or 'nothing'}")
                self.providers[name] = cls(config)
            elif kind not in type(self.providers[name]).devices:
                raise DriverUnavailable(
                    f"driver '{name}' cannot provide a {kind}; it provides: "
                    f"{', '.join(sorted(type(self.providers[name]).devices))}")
        imposed = [p.clock() for p in self.providers.values()]
        imposed = [c for c in imposed if c is not None]
        if clock is None:
            from ..clock import MonotonicClock
            clock = imposed[0] if imposed else MonotonicClock()
        self.clock = clock
        self.devices: dict[str, Device] = {}
        for kind, name in self.choice.items():
            device = self.providers[name].create(kind, clock)
            if not isinstance(device, INTERFACES[kind]):
                raise DriverUnavailable(
                    f"driver '{name}' returned {type(device).__name__} for {kind}, "
                    f"which does not implement fetchd.drivers.{INTERFACES[kind].__name__}")
            self.devices[kind] = device

    def __getitem__(self, kind: str) -> Device:
        return self.devices[kind]

    @property
    def description(self) -> RobotDescription:
        """The robot's geometry: ``robot.description`` refined by each driver in turn.

        Computed on each read, so read after :meth:`open` it includes what the
        devices reported (e.g. an arm's own joint limits).
        """
        desc = self._base_description
        for provider in self.providers.values():
            desc = provider.description(desc)
        return desc

    def wire_camera_pose(self) -> None:
        """Give a camera that cannot know where it looks (a RealSense on a pan/tilt head) the head's
        measured angles: each frame's ``camera_pose`` is then the head chain at those angles.

        A simulated camera knows its own pose and has no ``set_pose_source``. The angles are
        the head's latest reading when the frame arrives — tens of milliseconds after capture,
        a fraction of a degree at the head's speeds.
        """
        camera, head = self.devices.get("camera"), self.devices.get("head")
        if camera is None or head is None or not hasattr(camera, "set_pose_source"):
            return
        from ..description import camera_in_base
        chain = self.description.head

        def pose_at(_stamp: float):
            state = head.state()
            return camera_in_base(chain, state.pan, state.tilt)
        camera.set_pose_source(pose_at)

    def open(self) -> None:
        """Open every device; on any failure close the ones already open and re-raise."""
        opened: list[Device] = []
        try:
            for device in self.devices.values():
                device.open()
                opened.append(device)
        except BaseException:
            for device in reversed(opened):
                device.close()
            raise
        self.wire_camera_pose()

    def stop_all(self) -> list[str]:
        """Stop every device; one failing stop must not prevent the others. Returns the failures."""
        failed = []
        for kind, device in self.devices.items():
            try:
                device.stop()
            except Exception:
                log.exception("stopping the %s failed", kind)
                failed.append(kind)
        return failed

    def close(self) -> None:
        self.stop_all()
        for kind, device in self.devices.items():
            try:
                device.close()
            except Exception:
                log.exception("closing the %s failed", kind)
        for provider in self.providers.values():
            try:
                provider.close()
            except Exception:
                log.exception("closing driver %s failed", type(provider).__name__)

    def rpc_methods(self) -> dict[str, Callable[[dict], Any]]:
        methods: dict[str, Callable[[dict], Any]] = {}
        for provider in self.providers.values():
            methods.update(provider.rpc_methods())
        return methods
