"""Keyframes' map-frame points are placed once per pose and come out as keyframes.union gives them."""

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.localisation.keyframes import Keyframe, union
from fetchd.localisation.world_points import WorldPoints


def keyframes(n: int = 4) -> list[Keyframe]:
    rng = np.random.default_rng(3)
    return [Keyframe.make(i, float(i), Pose2D(i * 0.3, 0.0, 0.1 * i), Pose2D(i * 0.3, 0.05, 0.1 * i + 0.02),
                          rng.uniform(-2, 2, (30, 2)), 0.15) for i in range(n)]


def same(a, b) -> bool:
    return all(np.array_equal(x, y) for x, y in zip(a, b))


def test_the_union_is_keyframes_union_bit_for_bit_and_reuses_unmoved_keyframes():
    kfs = keyframes()
    wp = WorldPoints()
    assert same(wp.union(kfs), union(kfs)) and (wp.placed, wp.reused) == (4, 0)
    moved = kfs[:3] + [kfs[3].moved_to(Pose2D(1.0, 0.2, 0.5))]
    assert same(wp.union(moved), union(moved))
    assert (wp.placed, wp.reused) == (5, 3)                 # only the moved keyframe placed again
    assert same(wp.union(moved[1:]), union(moved[1:])) and wp.reused == 6


def test_the_cache_keeps_at_most_capacity_keyframes():
    kfs = keyframes(6)
    wp = WorldPoints(capacity=2)
    wp.union(kfs)
    assert wp.placed == 6
    wp.union(kfs[-2:])
    assert wp.reused == 2                                   # the last two were kept
    wp.union(kfs[:1])
    assert wp.placed == 7                                   # the first was dropped


def test_no_keyframes_is_empty_and_a_bad_capacity_is_refused():
    pts, nrm, planar = WorldPoints().union([])
    assert pts.shape == (0, 2) and nrm.shape == (0, 2) and planar.shape == (0,)
    with pytest.raises(ValueError, match="capacity must be >= 1"):
        WorldPoints(capacity=0)
