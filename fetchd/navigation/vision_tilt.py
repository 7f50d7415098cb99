"""Vision mode's head tilt: keep the target centred vertically, as the base keeps it horizontally.

Vision mode steers by the image alone, so the target must stay in it down to
the standoff. A fixed tilt cannot do that for every target: the camera sees
about ±21° vertically, and an object on a 0.45 m table seen from the 0.55 m
camera sits a few degrees below the horizon while one on the floor at the
standoff is some 50° below it. The old rule — one tilt far, a steeper one
within 1.2 m — kept floor objects but dropped table objects out of the top of
the image at exactly that range (seen in the bench), and the approach then
closed blind on a stale estimate.

So the tilt follows the detection's row the way the base follows its column:
once the box centre is more than ``stop_px`` above or below the principal
point, the head is re-aimed to put it on the centre row, and keeps being
re-aimed each sighting until it is within ``resume_px`` (the 60/40 px
hysteresis of the horizontal centring; the head does not chase every pixel of
jitter). The re-aim is computed from the tilt *at capture* (the camera's pitch
in the frame's own pose), not the last command, so a frame taken while the
head was still moving does not make it overshoot. Without a target in view the
head goes back to the search tilt (scanning, roaming) or holds (between
sightings of an approach: the target is most likely where it was last seen).

Stopping stays on the detection's depth: the range comes from the target's
depth-based estimate, which a centred target keeps fresh to the end.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


def camera_pitch(camera_pose: np.ndarray) -> float:
    """The elevation (rad, up positive) of the optical axis of a camera whose optical frame
    (x right, y down, z forward) is at ``camera_pose`` (4×4, in the base frame): the head's
    tilt at capture for a level base and no camera roll."""
    pose = np.asarray(camera_pose, dtype=float)
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise ValueError(f"camera pose must be a finite 4x4 transform, got shape {pose.shape}")
    z = pose[:3, 2]
    return math.atan2(float(z[2]), math.hypot(float(z[0]), float(z[1])))


def box_row(box: tuple[float, float, float, float]) -> float:
    """The row (px) of a detection box's centre; ``box`` is (x1, y1, x2, y2)."""
    if len(box) != 4:
        raise ValueError(f"detection box {box!r}: expected (x1, y1, x2, y2) pixels")
    return (float(box[1]) + float(box[3])) / 2.0


def track_tilt(row: float, cy: float, fy: float, tilt: float, centring: bool,
               stop_px: float, resume_px: float,
               lower: float, upper: float) -> tuple[float | None, bool]:
    """One sighting's tilt decision: ``(new_tilt or None to hold, centring)``.

    ``row``: the target's row (px, down positive); ``cy``, ``fy``: principal point row and
    focal length (px); ``tilt``: the camera's pitch at capture (rad, up positive);
    ``centring``: whether the last call was still re-aiming. Beyond ``stop_px`` off the centre
    row re-aiming starts, and it goes on until within ``resume_px``; the new tilt puts the row
    on the centre, clamped to [``lower``, ``upper``].
    """
    if not (fy > 0.0 and math.isfinite(fy)):
        raise ValueError(f"focal length fy={fy!r}: must be a positive number of pixels")
    if not (0.0 <= resume_px <= stop_px):
        raise ValueError(f"tilt hysteresis resume_px={resume_px!r}, stop_px={stop_px!r}: "
                         "need 0 <= resume_px <= stop_px")
    if not lower < upper:
        raise ValueError(f"tilt limits lower={lower!r} upper={upper!r}: need lower < upper")
    for name, v in (("row", row), ("cy", cy), ("tilt", tilt)):
        if not math.isfinite(v):
            raise ValueError(f"{name}={v!r}: must be finite")
    offset = row - cy
    if abs(offset) > stop_px:
        centring = True
    elif abs(offset) <= resume_px:
        centring = False
    if not centring:
        return None, False
    aim = tilt - math.atan2(offset, fy)      # a row below the centre (offset > 0) looks further down
    return min(upper, max(lower, aim)), True


@dataclass
class TiltTracker:
    """The tilt vision mode commands, from one sighting (or none) at a time.

    ``search``: the tilt while searching; ``lower``/``upper``: the range tracking may use
    (rad); ``stop_px``/``resume_px``: the vertical hysteresis.
    """

    search: float
    stop_px: float
    resume_px: float
    lower: float = -1.2
    upper: float = 0.8
    tilt: float | None = None          # the tilt last asked for
    centring: bool = False

    def __post_init__(self) -> None:
        if not self.lower <= self.search <= self.upper:
            raise ValueError(f"search tilt {self.search!r} outside the tracking range "
                             f"[{self.lower!r}, {self.upper!r}] rad")
        self.tilt = self.search if self.tilt is None else self.tilt

    def search_tilt(self) -> float:
        """Back to looking for the target."""
        self.tilt, self.centring = self.search, False
        return self.tilt

    def follow(self, row: float, cy: float, fy: float, capture_tilt: float) -> float:
        """The tilt to ask for after a sighting at ``row`` in a frame captured at ``capture_tilt``."""
        aim, self.centring = track_tilt(row, cy, fy, capture_tilt, self.centring,
                                        self.stop_px, self.resume_px, self.lower, self.upper)
        if aim is not None:
            self.tilt = aim
        return self.tilt
