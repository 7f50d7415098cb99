"""Random homes turn a bin's tag, and a person's face, towards floor a robot can stand on (:mod:`fetchd.sim_driver.bin_facing`)."""

from __future__ import annotations

import math

import pytest

from fetchd.sim_driver import bin_facing as bf
from fetchd.sim_driver.world_spec import BIN_SIZE, PERSON_DEPTH, Furniture, Part, random_home

WALL = (0.5, 0.5, 0.5, 1.0)


def _wall_at_x(x: float) -> Furniture:
    """A wall along y through x (10 m long)."""
    return Furniture("w", "walls", 0.0, 0.0, 0.0, (Part((x, 5.0, 1.0), (0.05, 5.0, 1.0), WALL),))


def test_a_bin_facing_a_wall_turns_to_the_nearest_open_heading():
    boxes = bf.footprint_boxes([_wall_at_x(3.0)])
    # the bin at x = 2.4 facing +x has 0.45 m of floor before the wall
    assert bf.front_clearance(2.4, 5.0, 0.0, BIN_SIZE[0], boxes, [], (10.0, 10.0)) < 0.5
    yaw = bf.open_facing(2.4, 5.0, 0.0, BIN_SIZE[0], boxes, [], (10.0, 10.0))
    assert abs(yaw) == pytest.approx(math.pi / 2, abs=1e-9)       # 45° still reaches the wall; 90° is clear
    assert bf.front_clearance(2.4, 5.0, yaw, BIN_SIZE[0], boxes, [], (10.0, 10.0)) >= bf.FRONT_CLEAR


def test_a_bin_with_a_clear_front_keeps_its_heading_and_a_placed_footprint_blocks():
    boxes = bf.footprint_boxes([_wall_at_x(9.0)])
    assert bf.open_facing(2.0, 5.0, 0.3, BIN_SIZE[0], boxes, [], (10.0, 10.0)) == pytest.approx(0.3)
    chair = (2.0 + 0.15 + 0.6, 5.0, 0.3)                          # a footprint 0.6 m in front of the tag
    assert bf.front_clearance(2.0, 5.0, 0.0, BIN_SIZE[0], boxes, [chair], (10.0, 10.0)) == 0.0
    assert bf.open_facing(2.0, 5.0, 0.0, BIN_SIZE[0], boxes, [chair], (10.0, 10.0)) != 0.0


@pytest.mark.parametrize("seed", range(1, 31))
def test_every_random_bin_has_floor_for_the_robot_in_front_of_its_tag(seed):
    """Before: a third of seeds 2-59 turned the tag to a wall or table with under 0.55 m of floor."""
    spec = random_home(seed, (0, 3))
    boxes = bf.footprint_boxes(spec.furniture)
    people = [(p.x, p.y, 0.2) for p in spec.people]
    for b in spec.bins:
        assert bf.front_clearance(b.x, b.y, b.yaw, BIN_SIZE[0], boxes, people, spec.size) >= 0.6, b


def test_random_people_face_open_floor():
    """Before: 57 of the 120 people in seeds 1-60 had under 0.8 m of floor (a robot-sized disc,
    the hand-over distance) in front of their face; after, 6 (crowded rooms: the clearest turn)."""
    short = 0
    for seed in range(1, 61):
        spec = random_home(seed, (0,))
        boxes = bf.footprint_boxes(spec.furniture)
        for p in spec.people:
            others = [(q.x, q.y, 0.2) for q in spec.people if q is not p] + [(b.x, b.y, 0.25) for b in spec.bins]
            short += bf.front_clearance(p.x, p.y, p.yaw, PERSON_DEPTH, boxes, others, spec.size) < 0.8
    assert short <= 8
