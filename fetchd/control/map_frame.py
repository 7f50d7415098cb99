"""The map frame: the correction from odometry to the localised pose (ROS's map <- odom).

Wheel odometry is smooth but drifts; localisation (:mod:`fetchd.localisation`)
estimates where the robot really is on the map, a little late and in jumps.
Keeping the two apart as a *correction* — ``map_pose = correction ∘ odom_pose``
— lets the control loop go on integrating odometry at its own rate while
every consumer of poses (the pose buffer perception places detections with, the
navigator, the manipulator, ``status``) reads the corrected pose through one
object. The correction is identity until localisation says otherwise, so with
localisation off everything is exactly odometry.

Thread-safe: the navigator's thread writes, any thread reads.
"""

from __future__ import annotations

import threading

from ..drivers.types import Pose2D


class MapFrame:
    """The current map <- odom correction, shared by everything that reads poses."""

    def __init__(self) -> None:
        self._correction = Pose2D()
        self._lock = threading.Lock()
        self.updates = 0

    @property
    def correction(self) -> Pose2D:
        with self._lock:
            return self._correction

    def set(self, correction: Pose2D) -> None:
        with self._lock:
            self._correction = correction
            self.updates += 1

    def to_map(self, odom: Pose2D) -> Pose2D:
        """An odometry pose in the map frame."""
        with self._lock:
            c = self._correction
        return c.compose(odom)

    def to_odom(self, pose: Pose2D) -> Pose2D:
        """A map pose in the odometry frame (what a goal given on the map is on the wheels)."""
        with self._lock:
            c = self._correction
        return c.inverse().compose(pose)
