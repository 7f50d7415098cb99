"""The correlative search's kernels: branch and bound finds exactly the exhaustive search's pose, for less."""

import dataclasses
import math

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.localisation import correlative
from fetchd.localisation.likelihood import LikelihoodField
from fetchd.localisation.matcher import MatchConfig, _lattice, _search
from fetchd.localisation.se2 import transform_points

from .synthetic import furnished_room, scan


def random_problem(rng: np.random.Generator, levels: int, reach: int, plateau: bool = False):
    """A random field (smooth blobs, or a flat plateau that makes ties) and scan, as the matcher lays them out."""
    h, w = rng.integers(20, 40, size=2)
    if plateau:
        img = np.zeros((h, w), np.float32)
        img[5:15, 5:15] = 0.5
    else:
        img = rng.random((h, w)).astype(np.float32) ** 4
    pts = np.column_stack([rng.uniform(-8, w + 8, 30), rng.uniform(-8, h + 8, 30)]) * 0.05
    field = LikelihoodField(np.sqrt(-2 * 0.01 * np.log(np.maximum(img, 1e-12))), np.zeros((h, w), np.int32),
                            np.zeros((1, 2)), np.array([[0.0, 1.0]]), np.array([True]), (0.0, 0.0), 0.05, 0.1)
    cfg = MatchConfig(reach * 0.05, math.radians(3.0), levels, 3, 0.5, 0.1, 0.5, 0.03)
    return field, pts, cfg


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("levels, reach", [(2, 3), (3, 6), (5, 9)])
def test_branch_and_bound_equals_the_exhaustive_search(seed, levels, reach):
    rng = np.random.default_rng(seed)
    field, pts, cfg = random_problem(rng, levels, reach, plateau=seed % 4 == 0)
    prior = Pose2D(float(rng.uniform(0, 1)), float(rng.uniform(0, 1)), float(rng.uniform(-3, 3)))
    _, _, r, base, bounds, wp = _lattice(field, pts, prior, cfg)
    assert r == reach
    want = correlative.exhaustive(bounds, wp, base, r)
    got = correlative.branch_and_bound(bounds, wp, base, r)
    assert got[:2] == want[:2]                      # same pose (ties to the lowest index), same score


def test_ties_go_to_the_lowest_lattice_index():
    bounds = np.zeros((2, 49), np.float32)          # a 7 x 7 raster, one point at its centre (cell 24)
    bounds[0, [24 + 7 + 1, 24 - 7 - 1]] = 1.0        # offsets (1, 1) and (-1, -1) both score 1
    bounds[1] = 1.0                                  # a valid (loose) bound everywhere
    base = np.array([[24]], np.int64)
    for kernel in (correlative.exhaustive, correlative.branch_and_bound):
        key, score, _ = kernel(bounds, 7, base, 1)
        assert score == 1.0 and correlative.unravel(key, 1) == (0, -1, -1), kernel.__name__


def test_the_matcher_search_finds_the_same_pose_at_every_depth_and_scores_fewer_poses():
    rng = np.random.default_rng(5)
    segs = furnished_room()
    field = LikelihoodField.from_points(np.concatenate([
        transform_points(p, scan(segs, p, 360.0, 720, rng=rng)) for p in (Pose2D(0.5, 0.5, 0.0), Pose2D(3.0, 3.0, 1.0))]))
    truth = Pose2D(1.5, 1.0, 0.3)
    pts = scan(segs, truth, 70.0, 160, rng=rng)
    prior = Pose2D(1.75, 0.85, 0.42)
    cfg = MatchConfig.of({})
    want, dth, _ = _search(field, pts, prior, dataclasses.replace(cfg, levels=1))
    assert math.hypot(want.x - truth.x, want.y - truth.y) < 0.06 and abs(want.theta - truth.theta) < 2 * dth
    for levels in (2, 3, 5, 8):
        got, _, _ = _search(field, pts, prior, dataclasses.replace(cfg, levels=levels))
        assert got == want, levels
    _, _, reach, base, bounds, wp = _lattice(field, pts, prior, cfg)
    _, _, every = correlative.exhaustive(bounds, wp, base, reach)
    _, _, scored = correlative.branch_and_bound(bounds, wp, base, reach)
    assert scored < every / 4, (scored, every)


def test_lattice_index_and_unravel_are_inverse():
    for a, i, j in [(0, -3, -3), (4, 0, 2), (7, 3, -1)]:
        assert correlative.unravel(correlative.lattice_index(a, i, j, 3), 3) == (a, i, j)


@pytest.mark.parametrize("bounds, base, reach, message", [
    (np.zeros((1, 9), np.float64), np.zeros((1, 1), np.int64), 0, "float32"),
    (np.zeros((1, 9), np.float32), np.zeros((1, 1), np.int32), 0, "int64"),
    (np.zeros((1, 9), np.float32), np.zeros((0, 1), np.int64), 0, "at least one heading"),
    (np.zeros((1, 9), np.float32), np.zeros((1, 1), np.int64), -1, "reach >= 0"),
    (np.zeros((1, 9), np.float32), np.full((1, 1), 4, np.int64), 2, "pad the raster"),
])
def test_bad_kernel_input_is_a_clear_error(bounds, base, reach, message):
    with pytest.raises(ValueError, match=message):
        correlative.branch_and_bound(bounds, 3, base, reach)


def test_warm_up_compiles_both_kernels():
    assert correlative.warm_up() >= 0.0
