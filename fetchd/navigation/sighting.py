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
    ``box``: (x1, y1, x2, y2) pixels, passed to the reactive check's exclusion.
    """

    stamp: float
    u: float
    cx: float
    fx: float
    world: tuple[float, float] | None = None
    range: float | None = None
    box: tuple[float, float, float, float] | None = None

    @property
    def offset_px(self) -> float:
        """Pixels right (+) or left (−) of the image centre."""
        return self.u - self.cx

    @property
    def bearing(self) -> float:
        """Angle (rad) of the target left (+) of the optical axis, the base's angular sense."""
        return -math.atan2(self.u - self.cx, self.fx)
