"""``SimProvider``: the ``sim`` driver, one pybullet world behind all four device interfaces.

Selected with ``[drivers] default = "sim"`` (or per device). The provider builds
the :class:`~.engine.Simulation` on first use and imposes its lockstep
:class:`~.sim_clock.SimClock` on the daemon (``clock()``), so the control loop's
sleeping is what steps the world. It offers the socket method ``sim_truth``
(ground truth for tests and benchmarks; nothing in the robot's logic reads it)
and, for ``perception.detector = "sim_groundtruth"``, the ground-truth detector.
"""

from __future__ import annotations

import logging
import threading
from typing import Any, Callable, Mapping

from .. import description
from ..clock import Clock
from ..drivers.interfaces import Device
from ..drivers.registry import DriverProvider
from ..errors import DriverUnavailable
from .arm import SimArm
from .base import SimBase
from .camera import SimCamera
from .engine import Simulation
from .groundtruth_detector import SimGroundTruthDetector
from .head import SimHead
from .params import SimParams
from .truth import GroundTruth
from .trial_world import FLOOR_ONLY

log = logging.getLogger(__name__)

_DEVICES = {"camera": SimCamera, "base": SimBase, "head": SimHead, "arm": SimArm}


class SimProvider(DriverProvider):
    """Builds simulated devices sharing one :class:`Simulation`."""

    devices = frozenset(_DEVICES)

    def __init__(self, config: Mapping[str, Any]) -> None:
        super().__init__(config)
        self.params = SimParams.from_config(config)
        #: the robot the sim builds: the description ``robot.description`` names
        self.robot = description.from_config(config)
        self._sim: Simulation | None = None
        self._lock = threading.Lock()
        self.created: dict[str, Device] = {}

    @property
    def sim(self) -> Simulation:
        """The simulation, built on first use."""
        with self._lock:
            if self._sim is None:
                prm = self.params
                if prm.world == "grasp-trial" and prm.trial_class in FLOOR_ONLY and prm.trial_surface == "table":
                    # a rule across two keys that the section's per-key checks cannot state
                    raise DriverUnavailable(
                        f"driver 'sim' cannot build its world: sim.trial_class = {prm.trial_class!r} is "
                        f"floor-only (too tall for a top-down grasp on a table); set sim.trial_surface "
                        f"to 'floor' or 'any'")
                try:
                    self._sim = Simulation(self.params, description=self.robot)
                except ModuleNotFoundError as exc:   # the face photos' packages (the sim extra)
                    raise DriverUnavailable(
                        f"driver 'sim' cannot build its world: {exc}. Install the extra with: "
                        f"pip install 'fetchd[sim]'") from exc
                log.info("sim driver: %s", self.describe())
            return self._sim

    @property
    def truth(self) -> GroundTruth:
        return GroundTruth(self.sim)

    def clock(self) -> Clock:
        return self.sim.clock

    def create(self, kind: str, clock: Clock) -> Device:
        if kind not in _DEVICES:
            raise DriverUnavailable(f"driver 'sim' cannot provide a {kind}; it provides: "
                                    f"{', '.join(sorted(_DEVICES))}")
        sim = self.sim
        if clock is not sim.clock:
            raise DriverUnavailable(
                "driver 'sim' runs on its own lockstep clock; every device must be built with "
                "SimProvider.clock() (the daemon does this when [drivers] choose 'sim')")
        if kind in self.created:
            return self.created[kind]
        device = _DEVICES[kind](sim, clock)
        self.created[kind] = device
        return device

    def groundtruth_detector(self, conf_threshold: float = 0.25) -> SimGroundTruthDetector:
        """The detector for ``perception.detector = "sim_groundtruth"``: boxes from this world's truth.

        Perception's backend choice asks for it (and warns that truth is in use).
        Needs the camera to exist (created by the daemon); frames rendered from
        now on keep their segmentation masks.
        """
        camera = self.created.get("camera")
        if camera is None:
            raise DriverUnavailable("sim_groundtruth needs the sim camera: set drivers.camera to 'sim'")
        return SimGroundTruthDetector(camera, conf_threshold=conf_threshold)

    def describe(self) -> dict:
        """What ``status`` and the logs say about the simulation (world, rates, faults in force)."""
        prm = self.params
        out = {"world": prm.world, "seed": prm.seed, "physics_hz": prm.physics_hz,
               "camera": f"{prm.camera_width}x{prm.camera_height} @ {prm.camera_rate_hz:g} Hz",
               "realtime": prm.realtime, "gui": prm.gui, "faults": prm.faults_active}
        if prm.world == "grasp-trial":   # the trial settings only mean something in a trial world
            out["trial"] = {"class": prm.trial_class, "surface": prm.trial_surface, "clutter": prm.trial_clutter}
        return out

    def known_faces(self) -> dict[str, Any]:
        """The face photo of each person in this world (what their face plates show)."""
        from .textures import face_photo
        return {person.face: face_photo(person.face) for person in self.sim.spec.people}

    def rpc_methods(self) -> dict[str, Callable[[dict], Any]]:
        return {"sim_truth": self._sim_truth}

    def _sim_truth(self, params: dict | None = None) -> dict:
        return self.truth.to_dict()

    def close(self) -> None:
        with self._lock:
            sim, self._sim = self._sim, None
        if sim is not None:
            sim.close()
