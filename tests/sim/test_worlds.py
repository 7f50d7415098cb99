"""Worlds: home-1 is fixed, random homes are a pure function of the seed and meet the brief."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.sim_driver.truth import GroundTruth
from fetchd.sim_driver.world_spec import (DOOR_KEEP_CLEAR, FIRST_CLASSES, MAX_EXTENT, REACH_FROM_EDGE,
                                          TABLE_MAX_HEIGHT, TARGET_CLASSES, _split_rooms, home_1, make_world,
                                          object_name, random_home)

from .helpers import make_sim

COCO = {"cup", "bottle", "bowl", "banana", "sports ball", "teddy bear"}


def test_same_seed_same_world_and_different_seeds_differ():
    assert random_home(7) == random_home(7)
    assert random_home(7) != random_home(8)
    assert home_1() == make_world("home-1", 99)


@pytest.mark.parametrize("seed", range(12))
def test_random_homes_meet_the_brief(seed):
    spec = random_home(seed, (0, 3))
    assert spec.size[0] <= MAX_EXTENT and spec.size[1] <= MAX_EXTENT
    assert len(spec.rooms) >= 2 and len(spec.doors) == len(spec.rooms) - 1
    assert {o.cls for o in spec.objects} == set(TARGET_CLASSES) and set(TARGET_CLASSES) <= COCO
    tables = [f for f in spec.furniture if f.kind == "table"]
    assert tables and all(t.top <= TABLE_MAX_HEIGHT for t in tables)
    for o in spec.objects:
        assert o.z == 0.0 or any(abs(o.z - t.top) < 1e-9 for t in tables)
        if o.z > 0.0:       # on a table: near its front or back edge, where the arm reaches it
            t = min(tables, key=lambda t: math.hypot(o.x - t.x, o.y - t.y))
            assert t.half_xy[1] - abs(o.y - t.y) <= REACH_FROM_EDGE + 1e-9
        assert 0.2 < o.x < spec.size[0] - 0.2 and 0.2 < o.y < spec.size[1] - 0.2
    assert [b.tag_id for b in spec.bins] == [0, 3]
    assert {p.face for p in spec.people} == {"astronaut", "grace_hopper"}
    x, y, _ = spec.robot_start
    for thing in [*spec.objects, *spec.bins, *spec.people]:
        assert math.hypot(thing.x - x, thing.y - y) > 0.3


def test_a_class_added_later_leaves_every_earlier_draw_of_a_seed_unchanged():
    """Seed 5 with tags 0 and 3 (pinned values, re-pinned when dividing walls were kept clear of
    doorways and when tables, and objects on them, were brought into the arm's reach): the later class is drawn after the people, so only the ball is new."""
    spec = random_home(5, (0, 3))
    assert [o.cls for o in spec.objects] == [*FIRST_CLASSES, *TARGET_CLASSES[len(FIRST_CLASSES):]]
    pinned = [("cup_1", 12.144279, 7.437709, 0.0), ("banana_1", 3.960897, 5.235545, 0.3),
              ("bowl_1", 7.279826, 3.343922, 0.28), ("bottle_1", 7.41384, 2.170518, 0.0)]
    assert [(o.name, round(o.x, 6), round(o.y, 6), o.z) for o in spec.objects[:4]] == pinned
    assert [(b.name, round(b.x, 6), round(b.y, 6)) for b in spec.bins] == [("bin_tag0", 10.897477, 7.72613),
                                                                           ("bin_tag3", 11.267321, 12.232688)]
    assert [(q.name, round(q.x, 6), round(q.y, 6)) for q in spec.people] == [
        ("person_astronaut", 1.749951, 5.046875), ("person_grace_hopper", 6.343677, 3.951517)]
    assert spec.robot_start == pytest.approx((2.369619, 1.933953, 1.110172), abs=1e-6)
    assert spec.objects[4].name == object_name("sports ball") == "sports_ball_1"


def test_home_1_is_the_documented_world():
    spec = home_1()
    assert spec.size == (10.0, 8.0) and len(spec.rooms) == 4
    assert [o.cls for o in spec.objects][:4] == ["cup", "banana", "bowl", "bottle"]
    assert [b.tag_id for b in spec.bins] == [0]
    assert len(spec.people) == 2


def test_built_worlds_are_deterministic_after_physics():
    """Two simulations of one seed, stepped alike, put every object at the same place."""
    poses = []
    for _ in range(2):
        sim = make_sim(world="random", seed=5)
        try:
            sim.clock.sleep_until(1.0)
            truth = GroundTruth(sim)
            poses.append((truth.robot_pose(), [(o["name"], o["x"], o["y"], o["z"]) for o in truth.objects()]))
        finally:
            sim.close()
    assert poses[0] == poses[1]


@pytest.mark.parametrize("world", [{}, {"world": "random", "seed": 5}, {"world": "random", "seed": 2}])
def test_objects_rest_where_the_spec_puts_them(world):
    sim = make_sim(**world)
    try:
        sim.clock.sleep_until(1.0)
        truth = GroundTruth(sim)
        for spec, got in zip(sim.spec.objects, truth.objects()):
            assert got["name"] == spec.name and got["class"] == spec.cls
            assert np.hypot(got["x"] - spec.x, got["y"] - spec.y) < 0.01
            assert abs(got["z"] - spec.z) < 0.01, f"{spec.name} fell or sank"
            pose = truth.object_pose(spec.name)
            assert np.allclose(pose[:3, 3], (got["x"], got["y"], got["z"]))
            yaw = math.atan2(pose[1, 0], pose[0, 0])
            assert abs(math.remainder(yaw - spec.yaw, 2 * math.pi)) < 0.01, f"{spec.name} turned"
            assert truth.object_top(spec.name) > spec.z + 0.02
            assert not truth.held_by_gripper(spec.name)
    finally:
        sim.close()


@pytest.mark.parametrize("seed", range(1, 41))
def test_no_dividing_wall_ends_inside_a_doorway(seed):
    """A wall that ends inside a door of the wall it meets cuts the doorway into two gaps, one too
    narrow for the robot (13 of seeds 1-20 did): every wall end keeps DOOR_KEEP_CLEAR from every door."""
    rng = np.random.Generator(np.random.PCG64(seed))
    size = (round(float(rng.uniform(8.0, MAX_EXTENT)), 1), round(float(rng.uniform(8.0, MAX_EXTENT)), 1))
    rooms, walls, doors = [], [], []
    _split_rooms(rng, (0.0, 0.0, *size), 0, rooms, walls, doors)
    assert len(rooms) >= 2 and len(doors) == len(rooms) - 1
    ends = [end for seg, _ in walls for end in (seg[:2], seg[2:])]
    near = [(e, d) for e in ends for d in doors if math.dist(e, d) < DOOR_KEEP_CLEAR - 1e-9]
    assert not near, f"wall ends inside doorways: {near}"
    assert doors == list(random_home(seed).doors)


def test_every_table_leaves_the_arm_a_top_down_grasp_with_a_pre_grasp():
    """A lying banana on the highest table: its grasp point (3.5 cm above the top) with the
    shortest pre-grasp (3 cm) above it is within the built-in arm's top-down reach from some
    base position; 0.45 m tables were not (the mission failed on joint limits, then re-searched)."""
    from fetchd.description import DEFAULT
    from fetchd.manipulation.grasping import PRE_GRASP_FALLBACKS
    from fetchd.manipulation.ik import TopDownIK, Unreachable

    ik = TopDownIK(DEFAULT.arm)
    ik.best_radius(TABLE_MAX_HEIGHT + 0.035 + min(PRE_GRASP_FALLBACKS))
    with pytest.raises(Unreachable):
        ik.best_radius(0.45 + 0.035 + min(PRE_GRASP_FALLBACKS))
    for t in (f for f in home_1().furniture if f.kind == "table"):
        assert t.top <= TABLE_MAX_HEIGHT
