"""Which way a random home's tag bin (and person) faces: towards floor a robot can stand on.

Why: a bin is found and dropped into by its AprilTag, on the bin's front face. The random homes
drew the bin's heading at random, and 7 of 20 measured (every third seed from 2 to 59) turned the
tag to a wall or a table with under 0.55 m of floor in front of it: a robot's body does not fit there, and
from anywhere it does fit the tag is seen at a grazing angle or not at all. No robot could deliver
to such a bin, and no user marks a bin that way; the mission bench was measuring the world, not the
robot. The bin keeps its drawn heading where its front is clear, else turns in 45° steps to the
nearest heading that is (or, in a crowded room, the clearest), with no extra random draws, so every
later draw of a seed stays the same.

People get the same rule: a person is found by the face and handed the object in front of them,
and nobody stands with their nose to a wall (random world 12: the astronaut faced one with
0.6 m of floor between, and a delivery to them timed out searching for the face).
"""

from __future__ import annotations

import math

#: a bin's front is clear when a disc of the robot's size (radius, m) fits everywhere along the
#: tag's normal from the tag out to FRONT_CLEAR (m): an approach's standoff with room to turn
ROBOT_RADIUS = 0.25
FRONT_CLEAR = 1.0
#: step (m) along the normal at which the disc is tried
STEP = 0.05
#: headings tried, as multiples of 45° from the drawn one: nearest first
TURNS = (0, 1, -1, 2, -2, 3, -3, 4)


def _disc_hits_box(px: float, py: float, r: float, cx: float, cy: float, yaw: float, hx: float, hy: float) -> bool:
    c, s = math.cos(yaw), math.sin(yaw)
    lx, ly = c * (px - cx) + s * (py - cy), -s * (px - cx) + c * (py - cy)
    return math.hypot(max(abs(lx) - hx, 0.0), max(abs(ly) - hy, 0.0)) < r


def footprint_boxes(furniture) -> list[tuple[float, float, float, float, float]]:
    """Every part of ``furniture`` as a floor box (centre x, y, yaw, half x, half y) in the world."""
    out = []
    for f in furniture:
        c, s = math.cos(f.yaw), math.sin(f.yaw)
        for p in f.parts:
            out.append((f.x + c * p.center[0] - s * p.center[1], f.y + s * p.center[0] + c * p.center[1],
                        f.yaw, p.half[0], p.half[1]))
    return out


def front_clearance(x: float, y: float, yaw: float, depth: float, boxes, discs, size) -> float:
    """How far (m, up to :data:`FRONT_CLEAR`; 0 if not at all) the centre of a robot-sized disc
    goes out along the normal of a bin at (x, y) facing ``yaw`` (tag on the face ``depth / 2``
    out) before the disc touches a box, a placed footprint ``(x, y, radius)`` or the house's edge
    (``size``)."""
    ux, uy = math.cos(yaw), math.sin(yaw)
    fx, fy = x + ux * depth / 2, y + uy * depth / 2
    d, reached = ROBOT_RADIUS, 0.0
    while d <= FRONT_CLEAR + 1e-9:
        px, py = fx + ux * d, fy + uy * d
        if (not (ROBOT_RADIUS <= px <= size[0] - ROBOT_RADIUS and ROBOT_RADIUS <= py <= size[1] - ROBOT_RADIUS)
                or any(_disc_hits_box(px, py, ROBOT_RADIUS, *b) for b in boxes)
                or any(math.hypot(px - dx, py - dy) < ROBOT_RADIUS + dr for dx, dy, dr in discs)):
            return reached
        reached, d = d, d + STEP
    return FRONT_CLEAR


def open_facing(x: float, y: float, drawn_yaw: float, depth: float, boxes, discs, size) -> float:
    """The heading nearest ``drawn_yaw`` (in 45° steps) whose front is clear, else the clearest."""
    best, best_clear = drawn_yaw, -1.0
    for k in TURNS:
        yaw = math.remainder(drawn_yaw + k * math.pi / 4, 2 * math.pi)
        clear = front_clearance(x, y, yaw, depth, boxes, discs, size)
        if clear >= FRONT_CLEAR:
            return yaw
        if clear > best_clear + 1e-9:
            best, best_clear = yaw, clear
    return best


def front_spot(x: float, y: float, yaw: float, depth: float) -> tuple[float, float, float]:
    """The footprint ``(x, y, radius)`` kept free in front of a bin for the robot (things placed
    after the bin, people and later objects, keep clear of it)."""
    out = depth / 2 + FRONT_CLEAR / 2
    return x + math.cos(yaw) * out, y + math.sin(yaw) * out, FRONT_CLEAR / 2
