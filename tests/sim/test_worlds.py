"""Worlds: home-1 is fixed, random homes are a pure function of the seed and meet the brief."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fetchd.sim_driver.truth import GroundTruth
from fetchd.sim_driver.world_spec import (MAX_EXTENT, REACH_FROM_EDGE, TABLE_MAX_HEIGHT, TARGET_CLASSES, home_1,
                                          make_world, random_home)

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


def test_objects_rest_where_the_spec_puts_them():
    sim = make_sim()
    try:
        sim.clock.sleep_until(1.0)
        truth = GroundTruth(sim)
        for spec, got in zip(sim.spec.objects, truth.objects()):
            assert got["name"] == spec.name and got["class"] == spec.cls
            assert np.hypot(got["x"] - spec.x, got["y"] - spec.y) < 0.01
            assert abs(got["z"] - spec.z) < 0.01, f"{spec.name} fell or sank"
    finally:
        sim.close()
