"""Home by the trail: the way the robot came, driven back, when the map has no path.

A map can fail to give a way home — a wall drawn twice across a doorway, a door
frame's stray hits closing the inflated gap — but the robot *drove* here, so
the path its centre took is a way back that was clear minutes ago. The trail is
kept as the sequence of positions (on the corrected map) the navigator recorded
each cycle. :func:`retrace` turns it into waypoints from now back to the visit
nearest home, cutting the loops of exploration out (a place passed twice is
left the second, later, time), about ``spacing`` apart; the path follower drives
them with the reactive check as the guard, as on any path.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np


def retrace(trail: Sequence[tuple[float, float]], home: tuple[float, float],
            spacing: float = 0.3, near: float = math.inf) -> list[tuple[float, float]]:
    """Waypoints from the trail's end back to ``home`` along the trail, loops cut; [] if no trail,
    or if it never came within ``near`` of ``home`` (the last leg would be off the floor driven)."""
    if len(trail) == 0:
        return []
    pts = np.asarray(trail, dtype=np.float64).reshape(-1, 2)
    d_home = np.hypot(pts[:, 0] - home[0], pts[:, 1] - home[1])
    start = int(np.argmin(d_home))            # the visit nearest home (the earliest such)
    if d_home[start] > near:
        return []
    back = pts[start:][::-1]                  # now -> that visit
    out = [tuple(back[0])]
    i, n = 0, len(back)
    while i < n - 1:
        here = back[i]
        d = np.hypot(back[i + 1:, 0] - here[0], back[i + 1:, 1] - here[1])
        near = np.nonzero(d <= spacing)[0]
        # leave a place the last time the trail was there (a loop's far end), else the next
        # point at least ``spacing`` on
        j = i + 1 + (int(near[-1]) if near.size else 0)
        far = np.nonzero(d[j - i - 1:] >= spacing)[0]
        nxt = j + int(far[0]) if far.size else n - 1
        i = max(nxt, i + 1)
        out.append(tuple(back[i]))
    if math.hypot(out[-1][0] - home[0], out[-1][1] - home[1]) > 1e-6:
        out.append((float(home[0]), float(home[1])))
    return [(float(x), float(y)) for x, y in out]
