"""The navigator's side of localisation: a scan per frame, the correction, a grid drawn once.

Each frame's rays are cast in the robot frame first; their obstacle hits in the
depth band are the *virtual laser scan* (as ``depthimage_to_laserscan`` makes
one) that :class:`~fetchd.localisation.localiser.Localiser` matches against its
keyframes. The localiser answers with the corrected pose at the frame's
capture, and the rays go into the grid there; the new map <- odom correction
goes to the robot's :class:`~fetchd.control.map_frame.MapFrame`, so the pose
buffer (and with it every detection), ``status`` and the manipulator read the
same corrected pose.

A loop closure moves keyframes already drawn. The grid is then **re-rendered**
from the keyframes' stored rays at their corrected poses, so a wall seen on the
way out and again on the way back is drawn once; the trail and the swept
footprint are re-drawn from the path, kept as poses relative to the keyframe
each was driven from. Only keyframes' rays are kept (thinned to one per end
cell), which bounds memory; the frames between keyframes are re-seen by the
next ones.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from ..drivers.types import Pose2D, RGBDFrame
from ..localisation.localiser import Localiser
from . import raycast
from .grid import OccupancyGrid

log = logging.getLogger(__name__)

ORIGIN = Pose2D()
#: the path is recorded every this many metres (the trail home, the re-rendered swept floor)
PATH_STEP = 0.05


@dataclass(frozen=True)
class Localised:
    """One frame localised: where it was taken on the map, its rays there, whether the map moved."""

    pose: Pose2D
    rays: raycast.RaySegments
    rebuilt: bool
    #: the scan says the robot stood still while its wheels turned a keyframe's worth (a wedged base)
    slipped: bool = False


class NavLocalisation:
    """Scans frames, keeps the map frame current, and re-renders the grid after a loop closure."""

    def __init__(self, config: Mapping[str, Any], nav_cfg: Any, map_frame, start_odom: Pose2D) -> None:
        self.config = config
        self.cfg = nav_cfg
        self.map_frame = map_frame
        section = config.get("localisation", {}) or {}
        self.enabled = bool(section.get("enabled", True))
        self.localiser = Localiser(config, start_odom) if self.enabled else None
        #: keyframe id -> its thinned rays in the robot frame
        self._rays: dict[int, raycast.RaySegments] = {}
        #: the path as (keyframe id, odometry relative to that keyframe's), or (None, odometry)
        #: before the first keyframe / with localisation off
        self._path: list[tuple[int | None, Pose2D]] = []
        self._last_recorded: Pose2D | None = None
        self._keyframe: tuple[int, Pose2D] | None = None   # (id, odom) of the newest keyframe
        self._generation = 0
        self.rebuilds = 0
        self.rebuild_ms = 0.0

    def localise(self, frame: RGBDFrame, odom: Pose2D) -> Localised:
        """Localise ``frame``, captured at odometry pose ``odom``; returns its rays on the map, and
        whether the wheels slipped (:mod:`fetchd.localisation.stillness`)."""
        local = raycast.cast(frame, ORIGIN, self.cfg)
        if self.localiser is None:
            return Localised(odom, raycast.transform(local, odom), False)
        hits = np.column_stack((local.bx[local.hit], local.by[local.hit]))
        update = self.localiser.update(odom, hits, frame.stamp)
        self.map_frame.set(self.localiser.correction)
        kf = update.keyframe
        if kf is not None:
            self._rays[kf.id] = raycast.thin(local, self.cfg.resolution / 2.0)
            self._keyframe = (kf.id, kf.odom)
        generation = self.localiser.generation
        rebuilt = generation != self._generation
        self._generation = generation
        return Localised(update.pose, raycast.transform(local, update.pose), rebuilt, update.slipped)

    def record_path(self, odom: Pose2D) -> None:
        """Remember where the robot's centre is now, every ``PATH_STEP`` metres (the trail)."""
        last = self._last_recorded
        if last is not None and math.hypot(odom.x - last.x, odom.y - last.y) < PATH_STEP:
            return
        self._last_recorded = odom
        if self._keyframe is None:
            self._path.append((None, odom))      # odometry is the map (localisation off or not yet)
        else:
            kid, kodom = self._keyframe
            self._path.append((kid, odom.relative_to(kodom)))

    def trail(self) -> list[tuple[float, float]]:
        """The positions the robot's centre passed through, oldest first, on the corrected map."""
        poses = {kf.id: kf.pose for kf in self.localiser.keyframes} if self.localiser else {}
        out = []
        for kid, rel in self._path:
            if kid is None:
                out.append((rel.x, rel.y))
            elif kid in poses:
                p = poses[kid].compose(rel)
                out.append((p.x, p.y))
        return out

    def rebuild(self, origin: Pose2D) -> OccupancyGrid:
        """A new grid drawn from every keyframe at its corrected pose, with the trail re-driven."""
        t0 = time.perf_counter()
        grid = OccupancyGrid(self.config, origin=origin)
        poses = {kf.id: kf.pose for kf in self.localiser.keyframes}
        for kid, rays in self._rays.items():
            pose = poses.get(kid)
            if pose is not None:
                grid.integrate_rays(raycast.transform(rays, pose))
        for x, y in self.trail():
            grid.mark_swept(x, y)
        self.rebuilds += 1
        self.rebuild_ms = (time.perf_counter() - t0) * 1000.0
        log.info("localisation: loop closure; grid re-rendered from %d keyframes in %.0f ms",
                 len(self._rays), self.rebuild_ms)
        return grid

    def status(self) -> dict:
        if self.localiser is None:
            return {"enabled": False}
        c = self.map_frame.correction
        return {"enabled": True, "correction": c.to_dict(), "rebuilds": self.rebuilds,
                "rebuild_ms": round(self.rebuild_ms, 1), **self.localiser.stats()}
