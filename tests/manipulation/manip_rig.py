"""A Manipulator on the fake drivers, a manual clock and analytic RGB-D scenes.

The fake arm slews to its targets at its top speed and its gripper closes to
whatever it is told (nothing stops its fingers): every grasp is a *miss*, which
is what the verification must catch. Frames are rendered from the head's
measured angles, so when the job tilts the head the next frame shows it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from fetchd import config as config_mod
from fetchd.clock import ManualClock
from fetchd.control.robot import Robot
from fetchd.description import camera_in_base
from fetchd.drivers.registry import DriverSet
from fetchd.events import EventBus
from fetchd.manipulation.manipulator import Manipulator
from fetchd.perception.results import Detection
from fetchd.testing.grasp_scenes import Cuboid, object_box, render

FRAME_PERIOD = 0.2


class StubPerception:
    """What the manipulator asks of perception: a listener slot and the tracked target (none)."""

    def __init__(self) -> None:
        self.listeners = []

    def add_listener(self, fn) -> None:
        self.listeners.append(fn)

    def best(self, key: str):
        return None


@dataclass
class Rig:
    robot: Robot
    clock: ManualClock
    manip: Manipulator
    events: list = field(default_factory=list)
    objects: tuple = (Cuboid(0.40, 0.0, 0.0, 0.12, 0.045, 0.05, 0.3),)
    label: str = "banana"
    tilts: list = field(default_factory=list)      # the head's tilt at each frame
    pans: list = field(default_factory=list)       # ... and its pan

    def frame(self):
        head = self.robot.drivers["head"].state()
        self.tilts.append(head.tilt)
        self.pans.append(head.pan)
        cam = camera_in_base(self.manip.description.head, head.pan, head.tilt)
        frame, labels = render(self.objects, cam, stamp=self.clock.now())
        try:
            dets = (Detection(self.label, 46, 0.9, *object_box(labels, 0)),)
        except ValueError:
            dets = ()
        return frame, dets

    def run(self, seconds: float, until=None) -> None:
        """Camera frames every FRAME_PERIOD, control-loop ticks in between."""
        end = self.clock.now() + seconds
        while self.clock.now() < end:
            frame, dets = self.frame()
            self.manip.cycle(frame, dets)
            if until is not None and until():
                return
            stop = self.clock.now() + FRAME_PERIOD
            while self.clock.now() < stop - 1e-9:
                self.robot.loop.step()

    def results(self) -> list[dict]:
        return [e for e in self.events if e["kind"] == "manipulation" and "result" in e]


def make_rig(tmp_path, **manipulation) -> Rig:
    over = {"drivers": {"default": "fake"}, "manipulation": {"max_repositions": 0, **manipulation}}
    cfg = config_mod.load(overrides=over)
    clock, wall = ManualClock(), ManualClock()
    drivers = DriverSet(cfg, clock)
    drivers.open()
    events = EventBus()
    robot = Robot(cfg, drivers, events=events, clock=clock, wall_clock=wall)
    robot.loop.step()
    manip = Manipulator(cfg, robot, StubPerception(), None, events, tmp_path, description=drivers.description)
    robot.stop_hooks.append(manip.cancel)
    rig = Rig(robot, clock, manip)
    events.subscribe(rig.events.append)
    return rig
