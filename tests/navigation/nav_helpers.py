"""Shared helpers for the navigation tests: config, synthetic frames, a reference Dijkstra,
a Navigator on a stub robot."""

from __future__ import annotations

import heapq
import importlib.util
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np

from fetchd.control.map_frame import MapFrame
from fetchd.drivers.types import Intrinsics, Pose2D
from fetchd.navigation.params import navigation_config
from fetchd.testing.synthetic import Box, Scene, camera_pose, render

ROOT = Path(__file__).resolve().parents[2]
INTR = Intrinsics.from_fov(160, 120, 69.0)   # small frames keep the tests fast
CAM = camera_pose(0.55, 0.0)


def cfg(**over):
    return navigation_config(**over)


def frame(scene: Scene, pose: Pose2D = Pose2D(), intr: Intrinsics = INTR, cam=CAM, stamp: float = 0.0):
    return render(scene, intr, cam, pose, stamp)


def wall_x(x: float, thickness: float = 0.2, half_width: float = 5.0, height: float = 2.5) -> Box:
    return Box(x, x + thickness, -half_width, half_width, 0.0, height)


def dijkstra_cost(blocked: np.ndarray, start, goal) -> float:
    """Reference optimum: plain Dijkstra under the planner's move rules (no heuristic)."""
    h, w = blocked.shape
    dist = {tuple(start): 0.0}
    heap = [(0.0, tuple(start))]
    done = set()
    while heap:
        d, (r, c) = heapq.heappop(heap)
        if (r, c) in done:
            continue
        done.add((r, c))
        if (r, c) == tuple(goal):
            return d
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                if not (dr or dc):
                    continue
                nr, nc = r + dr, c + dc
                if not (0 <= nr < h and 0 <= nc < w) or blocked[nr, nc]:
                    continue
                if dr and dc and blocked[r + dr, c] and blocked[r, c + dc]:
                    continue  # no squeezing between corner-touching obstacles
                nd = d + (math.sqrt(2.0) if dr and dc else 1.0)
                if nd < dist.get((nr, nc), math.inf):
                    dist[(nr, nc)] = nd
                    heapq.heappush(heap, (nd, (nr, nc)))
    return math.inf


class StubRobot:
    """What a Navigator needs of the robot: a pose, a sim clock, and motion calls it records."""

    def __init__(self, pose: Pose2D = Pose2D()) -> None:
        from fetchd.clock import ManualClock
        self.clock = ManualClock()
        self.odometry = SimpleNamespace(pose=pose)
        self.map_frame = MapFrame()
        self.drives: list[tuple[float, float]] = []
        self.heads: list[float] = []

    @property
    def pose(self) -> Pose2D:
        return self.map_frame.to_map(self.odometry.pose)

    def drive(self, linear, angular, duration, source=None):
        self.drives.append((linear, angular))

    def move_head(self, pan, tilt, duration, source=None):
        self.heads.append(tilt)

    def stop_base(self):
        pass


def stub_navigator(tmp_path, pose: Pose2D = Pose2D(), **nav_over):
    """A real Navigator on a StubRobot, with no perception confirming anything; returns
    (navigator, robot, the events it published)."""
    from fetchd import config as config_mod
    from fetchd.events import EventBus
    from fetchd.navigation.navigator import Navigator
    robot, events, seen = StubRobot(pose), EventBus(), []
    events.subscribe(seen.append)
    perception = SimpleNamespace(add_listener=lambda fn: None, best=lambda name: None)
    config = config_mod.load(overrides={"navigation": nav_over})
    nav = Navigator(config, robot, perception, SimpleNamespace(), events, tmp_path / "maps")
    return nav, robot, seen


def load_bench(name: str):
    """Import ``bench/<name>.py`` (the grid test reuses its per-ray reference implementation)."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "bench" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
