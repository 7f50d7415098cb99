"""A target sighting as the approach and vision controllers consume it.

Perception produces detections with a box in the image and (when depth allows)
a world position from the pose at capture; the navigator condenses each into a
:class:`Sighting`. Keeping this small type here, not perception's own, keeps
the controllers testable with hand-written sightings.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Sighting:
    """One detection of the target.

    ``stamp``: capture time; ``u``: horizontal pixel of the box centre;
    ``cx``, ``fx``: the image's principal point and focal length (px);
    ``world``: estimated (x, y) in the world frame, or None without depth;
    ``range``: distance from the base origin to the target (m), or None;
    ``box``: (x1, y1, x2, y2) pixels, passed to the reactive check's exclusion;
    ``heading``: the optical axis's heading (rad, map frame) when the frame was captured — the
    base's heading then plus the camera's pan — or None: with it, the target's bearing is a
    fixed heading on the map (:attr:`aim`), which a turn can servo on with odometry however
    late the sighting arrives.
    """

    stamp: float
    u: float
    cx: float
    fx: float
    world: tuple[float, float] | None = None
    range: float | None = None
    box: tuple[float, float, float, float] | None = None
    heading: float | None = None

    @property
    def offset_px(self) -> float:
        """Pixels right (+) or left (−) of the image centre."""
        return self.u - self.cx

    @property
    def bearing(self) -> float:
        """Angle (rad) of the target left (+) of the optical axis, the base's angular sense."""
        return -math.atan2(self.u - self.cx, self.fx)

    @property
    def aim(self) -> float | None:
        """The map heading (rad) that puts the target on the optical axis, or None without
        :attr:`heading`."""
        return None if self.heading is None else self.heading + self.bearing
