"""World descriptions: the fixed ``home-1``, homes generated from a seed, and grasp trials.

``grasp-trial`` worlds (:func:`.trial_world.grasp_trial`) are one room with one target
object in front of the robot, sometimes with clutter beside it: what
``bench/grasp.py`` runs its seeded grasps in.

A :class:`WorldSpec` is plain data (no pybullet), so worlds can be compared for
determinism, drawn top-down and built into physics by :mod:`.world_build`.
Generation uses only ``numpy.random.Generator(PCG64(seed))`` and a fixed order
of draws, so the same seed always yields the same world on every machine.

Coordinates: metres, the world frame's origin at the house's south-west
corner, z up. Every graspable object stands on the floor or on a table no
higher than ``TABLE_MAX_HEIGHT``, away from walls, where the arm can reach it
top-down.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from . import bin_facing

TARGET_CLASSES = ("cup", "banana", "bowl", "bottle", "sports ball")
#: the classes a random home placed before its bins and people; classes added later are placed
#: after the people, so that adding one leaves every seed's earlier draws (and so its world) unchanged
FIRST_CLASSES = TARGET_CLASSES[:4]
WALL_THICKNESS = 0.1
WALL_HEIGHT = 2.0
DOOR_WIDTH = 0.9
MAX_EXTENT = 15.0
#: a bin's depth (x, from the tagged face to the back wall), width and height, m
BIN_SIZE = (0.30, 0.40, 0.30)
#: a standing person's depth front to back (m): the torso (world_build's person)
PERSON_DEPTH = 0.24
#: tables are this high (m): coffee tables and benches. Higher ones put a lying banana's grasp
#: (3.5 cm above the top) plus the shortest pre-grasp (3 cm) above the built-in arm's top-down
#: reach, 0.46 m at best: a WidowX 250 on the base's top, as on a LoCoBot
TABLE_MIN_HEIGHT = 0.28
TABLE_MAX_HEIGHT = 0.36
#: free floor kept around tables so the robot (0.35 m across) can drive up to them
TABLE_CLEARANCE = 0.5
#: objects on tables stand at most this far in from an edge: the base stops with the edge
#: navigation.closing_gap (0.035 m) past its 0.2 m clearance radius, and the arm's top-down reach
#: at a table's height ends about 0.42 m ahead of the base centre, less an object's half-width
REACH_FROM_EDGE = 0.15

WALL_RGBA = (0.88, 0.86, 0.82, 1.0)
TABLE_RGBA = (0.55, 0.36, 0.2, 1.0)
CHAIR_RGBA = (0.3, 0.25, 0.2, 1.0)
BOX_RGBAS = ((0.7, 0.55, 0.35, 1.0), (0.45, 0.5, 0.6, 1.0), (0.6, 0.3, 0.3, 1.0))
BIN_RGBA = (0.15, 0.35, 0.75, 1.0)
SHIRTS = ((0.7, 0.2, 0.2, 1.0), (0.2, 0.3, 0.6, 1.0), (0.2, 0.55, 0.3, 1.0))


@dataclass(frozen=True)
class Part:
    """An axis-aligned (in its group's frame) box: centre and half-extents, metres."""

    center: tuple[float, float, float]
    half: tuple[float, float, float]
    rgba: tuple[float, float, float, float]


@dataclass(frozen=True)
class Furniture:
    """A static rigid group of boxes (wall set, table, chair) or a movable clutter box."""

    name: str
    kind: str                       # "walls" | "table" | "chair" | "box"
    x: float
    y: float
    yaw: float
    parts: tuple[Part, ...]
    movable: bool = False
    top: float = 0.0                # height of the top surface (tables)
    half_xy: tuple[float, float] = (0.0, 0.0)   # footprint half-extents (for placement and drawing)


@dataclass(frozen=True)
class ObjectSpec:
    """A graspable object of a COCO class standing at (x, y) on a surface at height z."""

    name: str
    cls: str
    x: float
    y: float
    z: float
    yaw: float


@dataclass(frozen=True)
class BinSpec:
    """An open bin whose front face (+x of its frame) carries an AprilTag tag36h11."""

    name: str
    tag_id: int
    x: float
    y: float
    yaw: float
    size: tuple[float, float, float] = BIN_SIZE


@dataclass(frozen=True)
class PersonSpec:
    """A standing person facing ``yaw`` with a photo face (see :mod:`.textures`)."""

    name: str
    face: str
    x: float
    y: float
    yaw: float
    shirt: tuple[float, float, float, float]


@dataclass(frozen=True)
class WorldSpec:
    name: str
    seed: int
    size: tuple[float, float]
    rooms: tuple[tuple[float, float, float, float], ...]     # (x0, y0, x1, y1)
    doors: tuple[tuple[float, float], ...]                   # doorway centres
    furniture: tuple[Furniture, ...]
    objects: tuple[ObjectSpec, ...]
    bins: tuple[BinSpec, ...]
    people: tuple[PersonSpec, ...]
    robot_start: tuple[float, float, float]
    notes: dict = field(default_factory=dict, compare=False)


# --- building blocks ---------------------------------------------------------------------

def _wall_parts(x0: float, y0: float, x1: float, y1: float, doors: list[float]) -> list[Part]:
    """Boxes for an axis-aligned wall from (x0, y0) to (x1, y1) with doorways at the given offsets."""
    horizontal = abs(y1 - y0) < 1e-9
    length = (x1 - x0) if horizontal else (y1 - y0)
    cuts = sorted(doors)
    spans, start = [], 0.0
    for d in cuts:
        spans.append((start, d - DOOR_WIDTH / 2))
        start = d + DOOR_WIDTH / 2
    spans.append((start, length))
    t, h = WALL_THICKNESS / 2, WALL_HEIGHT / 2
    parts = []
    for a, b in spans:
        if b - a < 0.05:
            continue
        mid = (a + b) / 2
        if horizontal:
            parts.append(Part((x0 + mid, y0, h), ((b - a) / 2 + t, t, h), WALL_RGBA))
        else:
            parts.append(Part((x0, y0 + mid, h), (t, (b - a) / 2 + t, h), WALL_RGBA))
    return parts


def table(name: str, x: float, y: float, yaw: float, w: float, d: float, h: float) -> Furniture:
    top_t, leg = 0.03, 0.025
    parts = [Part((0.0, 0.0, h - top_t / 2), (w / 2, d / 2, top_t / 2), TABLE_RGBA)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(Part((sx * (w / 2 - 0.05), sy * (d / 2 - 0.05), (h - top_t) / 2),
                              (leg, leg, (h - top_t) / 2), TABLE_RGBA))
    return Furniture(name, "table", x, y, yaw, tuple(parts), top=h, half_xy=(w / 2, d / 2))


def chair(name: str, x: float, y: float, yaw: float) -> Furniture:
    s, seat_h, leg = 0.21, 0.45, 0.02
    parts = [Part((0.0, 0.0, seat_h - 0.02), (s, s, 0.02), CHAIR_RGBA),
             Part((-s + 0.02, 0.0, seat_h + 0.22), (0.02, s, 0.22), CHAIR_RGBA)]
    for sx in (-1, 1):
        for sy in (-1, 1):
            parts.append(Part((sx * (s - 0.03), sy * (s - 0.03), (seat_h - 0.04) / 2),
                              (leg, leg, (seat_h - 0.04) / 2), CHAIR_RGBA))
    return Furniture(name, "chair", x, y, yaw, tuple(parts), top=seat_h, half_xy=(s, s))


def clutter_box(name: str, x: float, y: float, yaw: float, half: tuple[float, float, float],
                rgba) -> Furniture:
    return Furniture(name, "box", x, y, yaw, (Part((0.0, 0.0, half[2]), half, rgba),),
                     movable=True, top=2 * half[2], half_xy=(half[0], half[1]))


def walls(size: tuple[float, float], inner: list[tuple[tuple[float, float, float, float], list[float]]]) -> Furniture:
    """The outer walls of a size[0]×size[1] house plus inner walls (segment, doorway offsets)."""
    w, d = size
    parts = []
    for seg in ((0.0, 0.0, w, 0.0), (0.0, d, w, d), (0.0, 0.0, 0.0, d), (w, 0.0, w, d)):
        parts += _wall_parts(*seg, [])
    for seg, doors in inner:
        parts += _wall_parts(*seg, doors)
    return Furniture("walls", "walls", 0.0, 0.0, 0.0, tuple(parts), half_xy=(w / 2, d / 2))


# --- home-1 ------------------------------------------------------------------------------

def home_1() -> WorldSpec:
    """The fixed world of the docs and quickstart: four rooms in a 10 m × 8 m house.

    The robot starts in the living room facing +x with 1.5 m of free floor ahead
    and a cup on the table beyond it, a banana on the floor ahead-left, and the
    tag-0 bin by the west wall behind it to the left.
    """
    size = (10.0, 8.0)
    inner = [((5.0, 0.0, 5.0, 8.0), [2.0, 6.5]),      # west | east, doors into kitchen and bedroom
             ((5.0, 4.5, 10.0, 4.5), [2.5]),           # kitchen | bedroom
             ((0.0, 5.0, 5.0, 5.0), [3.5])]            # living | study
    furniture = (
        walls(size, inner),
        table("living_table", 3.4, 2.6, 0.0, 0.9, 0.6, 0.34),
        chair("living_chair", 3.4, 1.8, math.pi / 2),
        clutter_box("living_box", 1.0, 0.7, 0.3, (0.2, 0.15, 0.15), BOX_RGBAS[0]),
        table("kitchen_table", 7.5, 2.0, 0.0, 1.2, 0.7, 0.36),
        chair("kitchen_chair", 7.5, 2.8, -math.pi / 2),
        clutter_box("kitchen_box", 9.3, 0.6, 0.0, (0.25, 0.2, 0.2), BOX_RGBAS[1]),
        table("study_table", 1.5, 7.0, 0.0, 1.0, 0.6, 0.36),
        clutter_box("bedroom_box", 9.2, 7.2, 0.5, (0.3, 0.2, 0.25), BOX_RGBAS[2]),
    )
    objects = (
        ObjectSpec("cup_1", "cup", 3.05, 2.55, 0.34, 0.0),
        ObjectSpec("banana_1", "banana", 2.2, 3.6, 0.0, 0.4),
        ObjectSpec("bowl_1", "bowl", 7.3, 1.9, 0.36, 0.0),
        ObjectSpec("bottle_1", "bottle", 2.5, 6.4, 0.0, 0.0),
        ObjectSpec("cup_2", "cup", 7.8, 6.0, 0.0, 1.2),
    )
    bins = (BinSpec("bin_tag0", 0, 0.5, 4.2, 0.0),)
    people = (PersonSpec("person_astronaut", "astronaut", 8.2, 3.2, math.pi, SHIRTS[0]),
              PersonSpec("person_grace_hopper", "grace_hopper", 7.0, 6.8, -math.pi / 2, SHIRTS[1]))
    rooms = ((0.0, 0.0, 5.0, 5.0), (5.0, 0.0, 10.0, 4.5), (5.0, 4.5, 10.0, 8.0), (0.0, 5.0, 5.0, 8.0))
    doors = ((5.0, 2.0), (5.0, 6.5), (7.5, 4.5), (3.5, 5.0))
    return WorldSpec("home-1", 0, size, rooms, doors, furniture, objects, bins, people, (1.2, 2.6, 0.0))


# --- random homes --------------------------------------------------------------------------

class _Placer:
    """Rejection sampling of footprints that keep clear of each other, walls and doorways."""

    def __init__(self, rng: np.random.Generator, doors: list[tuple[float, float]]) -> None:
        self.rng = rng
        self.taken: list[tuple[float, float, float]] = []    # (x, y, radius)
        self.doors = doors

    def place(self, room, radius: float, margin: float = 0.25, tries: int = 60):
        x0, y0, x1, y1 = room
        lo_x, hi_x = x0 + WALL_THICKNESS / 2 + radius + margin, x1 - WALL_THICKNESS / 2 - radius - margin
        lo_y, hi_y = y0 + WALL_THICKNESS / 2 + radius + margin, y1 - WALL_THICKNESS / 2 - radius - margin
        if lo_x >= hi_x or lo_y >= hi_y:
            return None
        for _ in range(tries):
            x, y = float(self.rng.uniform(lo_x, hi_x)), float(self.rng.uniform(lo_y, hi_y))
            if any(math.hypot(x - dx, y - dy) < radius + 0.9 for dx, dy in self.doors):
                continue
            if any(math.hypot(x - tx, y - ty) < radius + tr + margin for tx, ty, tr in self.taken):
                continue
            self.taken.append((x, y, radius))
            return x, y
        return None

    def place_any(self, rooms, first: int, radius: float, margin: float = 0.25):
        """Try room ``first``, then every other room in order; None only if no room has space."""
        order = [first] + [i for i in range(len(rooms)) if i != first]
        for m in (margin, 0.05):          # a crowded home: accept tighter spacing before giving up
            for i in order:
                spot = self.place(rooms[i], radius, m, tries=120)
                if spot is not None:
                    return spot
        return None


#: a dividing wall ends at least this far from the centre of a door in the wall it meets: half the
#: door, the wall's own half thickness, and room for a 0.35 m robot to turn through the doorway
#: (a wall ending inside a doorway cuts it into two gaps, one too narrow for anything)
DOOR_KEEP_CLEAR = DOOR_WIDTH / 2 + WALL_THICKNESS / 2 + 0.45
#: the share of a room's length where a dividing wall may go (first try, then the wider fallback)
SPLIT_SHARE = (0.4, 0.6)
SPLIT_SHARE_WIDEST = (0.3, 0.7)


def _clear_cut(cut: float, lo: float, hi: float, blocked: list[float]) -> float | None:
    """``cut`` if it is :data:`DOOR_KEEP_CLEAR` from every door centre in ``blocked``, else the
    nearest position within [lo, hi] that is (rounded to 0.1 m as cuts are), or None."""
    def clear(c: float) -> bool:
        return all(abs(c - b) >= DOOR_KEEP_CLEAR for b in blocked)

    if clear(cut):
        return cut
    candidates = [c for b in blocked for c in (b - DOOR_KEEP_CLEAR, b + DOOR_KEEP_CLEAR)]
    candidates = [round(math.floor(c * 10) / 10 if c < cut else math.ceil(c * 10) / 10, 1) for c in candidates]
    ok = [c for c in candidates if lo <= c <= hi and clear(c)]
    return min(ok, key=lambda c: abs(c - cut)) if ok else None


def _doors_on_line(doors: list, axis: int, at: float, lo: float, hi: float) -> list[float]:
    """The other coordinate of every door on the wall line ``coord[axis] == at`` between lo and hi."""
    return [d[1 - axis] for d in doors if abs(d[axis] - at) < 1e-6 and lo < d[1 - axis] < hi]


def _split_rooms(rng, rect, depth: int, rooms: list, walls_out: list, doors: list) -> None:
    """Split ``rect`` in two by a wall with one door, recursively (three levels, rooms of 5 m or
    less stay whole). A dividing wall never ends inside a door of the wall it meets: it moves
    along the room (deterministically, no extra draws) or, with no clear place, the room stays whole."""
    x0, y0, x1, y1 = rect
    w, d = x1 - x0, y1 - y0
    if depth >= 3 or max(w, d) < 5.0:
        rooms.append(rect)
        return
    if w >= d:
        cut = round(float(x0 + w * rng.uniform(*SPLIT_SHARE)), 1)
        door = round(float(rng.uniform(0.5 + DOOR_WIDTH / 2, d - 0.5 - DOOR_WIDTH / 2)), 2)
        # the new wall (x = cut) ends on the walls y = y0 and y = y1: keep clear of their doors
        blocked = _doors_on_line(doors, 1, y0, x0, x1) + _doors_on_line(doors, 1, y1, x0, x1)
        cut = _clear_cut(cut, x0 + w * SPLIT_SHARE_WIDEST[0], x0 + w * SPLIT_SHARE_WIDEST[1], blocked)
        if cut is None:
            rooms.append(rect)
            return
        walls_out.append(((cut, y0, cut, y1), [door]))
        doors.append((cut, y0 + door))
        halves = ((x0, y0, cut, y1), (cut, y0, x1, y1))
    else:
        cut = round(float(y0 + d * rng.uniform(*SPLIT_SHARE)), 1)
        door = round(float(rng.uniform(0.5 + DOOR_WIDTH / 2, w - 0.5 - DOOR_WIDTH / 2)), 2)
        blocked = _doors_on_line(doors, 0, x0, y0, y1) + _doors_on_line(doors, 0, x1, y0, y1)
        cut = _clear_cut(cut, y0 + d * SPLIT_SHARE_WIDEST[0], y0 + d * SPLIT_SHARE_WIDEST[1], blocked)
        if cut is None:
            rooms.append(rect)
            return
        walls_out.append(((x0, cut, x1, cut), [door]))
        doors.append((x0 + door, cut))
        halves = ((x0, y0, x1, cut), (x0, cut, x1, y1))
    for half in halves:
        _split_rooms(rng, half, depth + 1, rooms, walls_out, doors)


def object_name(cls: str, k: int = 1) -> str:
    """The name of the ``k``-th object of a class: ``cup_1``, ``sports_ball_1`` (no spaces in names)."""
    return f"{cls.replace(' ', '_')}_{k}"


def _place_object(rng, placer: _Placer, rooms, tables: list[Furniture], objects: list[ObjectSpec],
                  cls: str, seed: int) -> ObjectSpec:
    """One object of ``cls``: on a table near its front or back edge half the time, else on the floor."""
    if tables and rng.uniform() < 0.5:
        t = tables[int(rng.integers(0, len(tables)))]
        # near the front or back edge (within REACH_FROM_EDGE): the arm reaches it from beside the table
        hx = t.half_xy[0] - 0.12
        x = t.x + float(rng.uniform(-hx, hx))
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        y = t.y + side * (t.half_xy[1] - float(rng.uniform(0.07, REACH_FROM_EDGE)))
        if not any(math.hypot(x - o.x, y - o.y) < 0.18 for o in objects):
            return ObjectSpec(object_name(cls), cls, x, y, t.top, float(rng.uniform(-math.pi, math.pi)))
    spot = placer.place_any(rooms, int(rng.integers(0, len(rooms))), 0.12, margin=0.35)
    if spot is None:
        raise RuntimeError(f"seed {seed}: no floor space for the {cls}")
    return ObjectSpec(object_name(cls), cls, spot[0], spot[1], 0.0, float(rng.uniform(-math.pi, math.pi)))


def random_home(seed: int, tag_ids: tuple[int, ...] = (0,)) -> WorldSpec:
    """A home of 8–15 m per side split into rooms with doorways, furnished, from ``seed``."""
    rng = np.random.Generator(np.random.PCG64(seed))
    size = (round(float(rng.uniform(8.0, MAX_EXTENT)), 1), round(float(rng.uniform(8.0, MAX_EXTENT)), 1))
    rooms: list = []
    inner: list = []
    doors: list = []
    _split_rooms(rng, (0.0, 0.0, size[0], size[1]), 0, rooms, inner, doors)
    placer = _Placer(rng, doors)
    furniture = [walls(size, inner)]
    tables: list[Furniture] = []
    start_room = rooms[0]
    start = placer.place(start_room, 0.45, margin=0.3)
    if start is None:
        raise RuntimeError(f"seed {seed}: no room for the robot in {start_room}")
    robot_start = (start[0], start[1], float(rng.uniform(-math.pi, math.pi)))
    for i, room in enumerate(rooms):
        w = float(rng.uniform(0.6, 1.2))
        d = float(rng.uniform(0.5, 0.8))
        h = round(float(rng.uniform(TABLE_MIN_HEIGHT, TABLE_MAX_HEIGHT)), 2)
        spot = placer.place(room, math.hypot(w, d) / 2, margin=TABLE_CLEARANCE)
        if spot is not None:
            t = table(f"table_{i}", spot[0], spot[1], 0.0, w, d, h)
            tables.append(t)
            furniture.append(t)
        for j in range(int(rng.integers(0, 3))):
            spot = placer.place(room, 0.32)
            if spot is not None:
                furniture.append(chair(f"chair_{i}_{j}", spot[0], spot[1], float(rng.uniform(-math.pi, math.pi))))
        for j in range(int(rng.integers(0, 4))):
            half = (float(rng.uniform(0.12, 0.3)), float(rng.uniform(0.12, 0.3)), float(rng.uniform(0.1, 0.25)))
            spot = placer.place(room, math.hypot(half[0], half[1]))
            if spot is not None:
                furniture.append(clutter_box(f"box_{i}_{j}", spot[0], spot[1], float(rng.uniform(0, math.pi)),
                                             half, BOX_RGBAS[int(rng.integers(0, len(BOX_RGBAS)))]))
    objects: list[ObjectSpec] = []
    for cls in FIRST_CLASSES:
        objects.append(_place_object(rng, placer, rooms, tables, objects, cls, seed))
    bins = []
    for tag in tag_ids:
        spot = placer.place_any(rooms, int(rng.integers(0, len(rooms))), 0.3)
        if spot is None:
            raise RuntimeError(f"seed {seed}: no floor space for the bin of tag {tag}")
        yaw = bin_facing.open_facing(spot[0], spot[1], float(rng.uniform(-math.pi, math.pi)), BIN_SIZE[0],
                                     bin_facing.footprint_boxes(furniture), placer.taken[:-1], size)   # not the bin's own
        placer.taken.append(bin_facing.front_spot(spot[0], spot[1], yaw, BIN_SIZE[0]))
        bins.append(BinSpec(f"bin_tag{tag}", int(tag), spot[0], spot[1], yaw))
    people = []
    for k, face in enumerate(("astronaut", "grace_hopper")):
        spot = placer.place_any(rooms, (k + 1) % len(rooms), 0.3)
        if spot is None:
            raise RuntimeError(f"seed {seed}: no floor space for person {face}")
        # a person faces open floor too (nobody stands with their nose to a wall): the face is how
        # the robot finds them, and the hand-over is made in front of them
        yaw = bin_facing.open_facing(spot[0], spot[1], float(rng.uniform(-math.pi, math.pi)), PERSON_DEPTH,
                                     bin_facing.footprint_boxes(furniture), placer.taken[:-1], size)
        placer.taken.append(bin_facing.front_spot(spot[0], spot[1], yaw, PERSON_DEPTH))
        people.append(PersonSpec(f"person_{face}", face, spot[0], spot[1], yaw, SHIRTS[k % len(SHIRTS)]))
    for cls in TARGET_CLASSES[len(FIRST_CLASSES):]:
        objects.append(_place_object(rng, placer, rooms, tables, objects, cls, seed))
    return WorldSpec("random", seed, size, tuple(rooms), tuple(doors), tuple(furniture), tuple(objects),
                     tuple(bins), tuple(people), robot_start)


WORLDS = ("home-1", "random", "grasp-trial")


def make_world(name: str, seed: int, tag_ids=(0,), trial_class: str = "banana", trial_surface: str = "any",
               trial_clutter: str = "any") -> WorldSpec:
    """The world named in config: ``home-1``, ``random`` from ``seed``, or ``grasp-trial``.

    ``grasp-trial`` is :func:`.trial_world.grasp_trial` of ``seed`` with the ``trial_*``
    settings (which the other worlds ignore); it has no bins, so ``tag_ids``
    does not apply to it.
    """
    if name == "home-1":
        spec = home_1()
        if tuple(tag_ids) != (0,):
            extra = []
            for k, tag in enumerate(tag_ids):
                extra.append(BinSpec(f"bin_tag{tag}", int(tag), 0.5, 4.2 - 0.6 * k, 0.0))
            spec = WorldSpec(spec.name, spec.seed, spec.size, spec.rooms, spec.doors, spec.furniture,
                             spec.objects, tuple(extra), spec.people, spec.robot_start)
        return spec
    if name == "random":
        return random_home(seed, tuple(tag_ids))
    if name == "grasp-trial":
        from .trial_world import grasp_trial   # it builds on this module's blocks
        return grasp_trial(seed, trial_class, trial_surface, trial_clutter)
    raise ValueError(f"unknown world {name!r}; known worlds: {', '.join(repr(w) for w in WORLDS)}")
