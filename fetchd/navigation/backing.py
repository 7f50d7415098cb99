"""How far the base may back straight up: over floor its own footprint swept.

The camera looks ahead, so a backward move is blind; the map is all that knows what is
behind. Floor the robot's footprint has swept (``OccupancyGrid.swept``) is floor it stood
on, so backing over it cannot meet anything the robot did not already clear, unless that
thing has moved in since (the grid's occupied cells are checked too). A place that backs
away from a bin to see its tag (:mod:`fetchd.manipulation.placing`) asks here first.
"""

from __future__ import annotations

import math

from ..drivers.types import Pose2D

#: the step (m) at which the footprint's back edge is tried
STEP = 0.02


def room_behind(grid, pose: Pose2D, radius: float, limit: float) -> float:
    """How far (m, up to ``limit``) the base at ``pose`` (map frame) backs straight up before
    the back of its footprint (``radius`` behind its centre) leaves swept floor or meets an
    occupied cell."""
    ux, uy = -math.cos(pose.theta), -math.sin(pose.theta)
    swept, occupied = grid.swept, grid.occupied()
    d = 0.0
    while d + STEP <= limit + 1e-9:
        edge = radius + d + STEP
        r, c = grid.world_to_cell(pose.x + ux * edge, pose.y + uy * edge)
        if not grid.in_bounds(r, c) or not swept[r, c] or occupied[r, c]:
            break
        d += STEP
    return d
