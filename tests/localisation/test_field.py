"""The likelihood field, thinning and the SE(2) helpers the matcher stands on."""

import math

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from fetchd.drivers.types import Pose2D
from fetchd.localisation.likelihood import LikelihoodField
from fetchd.localisation.se2 import between, compose, inverse, transform_points
from fetchd.localisation.thinning import thin


def wall(y: float = 2.013, n: int = 200) -> np.ndarray:
    return np.stack([np.linspace(-2.0, 2.0, n), np.full(n, y)], axis=1)


def test_the_field_is_high_on_the_map_and_falls_off_with_distance():
    f = LikelihoodField.from_points(wall(), resolution=0.05, sigma=0.1, margin=1.0)
    on = f.score(wall()[20:-20])
    near = f.score(wall()[20:-20] + [0.0, 0.1])
    far = f.score(wall()[20:-20] + [0.0, 0.6])
    assert on > 0.95 and near == pytest.approx(math.exp(-0.5), abs=0.08) and far < 1e-4
    assert f.score(np.zeros((0, 2))) == 0.0
    assert f.score(np.array([[50.0, 50.0]])) < 1e-6         # off the raster: the border's ~0


def test_closest_points_keep_the_wall_off_the_cell_grid():
    """A wall at y = 2.013 is found at 2.013, not at a cell centre (2.025) or edge (2.0)."""
    f = LikelihoodField.from_points(wall())
    m, n, planar = f.closest(np.array([[0.3, 1.8], [-0.7, 2.3]]))
    assert np.allclose(m[:, 1], 2.013, atol=1e-9)
    assert np.allclose(np.abs(n[:, 1]), 1.0, atol=1e-6) and planar.all()


def test_a_lone_point_is_not_on_a_line():
    f = LikelihoodField.from_points(np.array([[0.0, 0.0]]))
    _, _, planar = f.closest(np.array([[0.2, 0.1]]))
    assert not planar[0]


def test_normals_given_by_the_caller_are_used_sign_free():
    pts = wall()
    normals = np.tile([0.0, 1.0], (len(pts), 1))
    normals[::2] *= -1.0
    f = LikelihoodField.from_points(pts, normals=normals, planar=np.ones(len(pts), bool))
    _, n, planar = f.closest(np.array([[0.0, 1.9]]))
    assert abs(n[0, 1]) == pytest.approx(1.0) and planar[0]


@pytest.mark.parametrize("kwargs, message", [
    ({"points_world": np.zeros((0, 2))}, "at least one map point"),
    ({"points_world": np.array([[0.0, math.nan]])}, "must be finite"),
    ({"points_world": wall(), "resolution": 0.0}, "resolution and sigma must be > 0"),
    ({"points_world": wall(), "normals": np.zeros((200, 2))}, "both normals and planar"),
    ({"points_world": wall(), "normals": np.zeros((3, 2)), "planar": np.zeros(3, bool)}, "one row per point"),
])
def test_bad_field_input_is_a_clear_error(kwargs, message):
    with pytest.raises(ValueError, match=message):
        LikelihoodField.from_points(**kwargs)


def test_each_bound_level_is_the_maximum_over_the_window_ahead():
    """Level h holds, per cell, the padded likelihood's maximum over the 2**h square ahead of it: the
    upper bound branch and bound needs (a centred window would let a node underrate a child)."""
    f = LikelihoodField.from_points(wall(n=40) + np.random.default_rng(0).normal(0, 0.05, (40, 2)))
    pad, levels = 3, 4
    b = f.bounds(levels, pad)
    h, w = f.shape
    assert b.shape == (levels, (h + 2 * pad) * (w + 2 * pad)) and b.dtype == np.float32
    grid = b.reshape(levels, h + 2 * pad, w + 2 * pad)
    assert np.array_equal(grid[0, pad:-pad, pad:-pad], f.likelihood)
    assert not grid[0, :pad].any() and not grid[0, :, -pad:].any()           # the zero band
    rng = np.random.default_rng(1)
    for level in range(1, levels):
        k = 2 ** level
        for r, c in zip(rng.integers(0, h + 2 * pad, 200), rng.integers(0, w + 2 * pad, 200)):
            assert grid[level, r, c] == grid[0, r:r + k, c:c + k].max()
    assert f.bounds(levels, pad) is b                                          # cached
    with pytest.raises(ValueError, match="levels >= 1"):
        f.bounds(0, pad)


def test_thinning_keeps_one_mean_per_square_and_caps_the_count():
    pts = np.array([[0.01, 0.01], [0.03, 0.03], [0.26, 0.0], [0.27, 0.02]])
    out = thin(pts, 0.05)
    assert len(out) == 2 and np.allclose(out, [[0.02, 0.02], [0.265, 0.01]])
    assert len(thin(wall(n=400), 0.01, max_points=50)) == 50
    assert thin(np.zeros((0, 2)), 0.05).shape == (0, 2)
    with pytest.raises(ValueError, match="voxel must be > 0"):
        thin(pts, 0.0)


poses = st.builds(Pose2D, st.floats(-10, 10), st.floats(-10, 10), st.floats(-math.pi, math.pi - 1e-9))


@settings(max_examples=50, deadline=None)
@given(a=poses, b=poses)
def test_between_undoes_compose(a, b):
    back = compose(a, between(a, b))
    assert math.hypot(back.x - b.x, back.y - b.y) < 1e-9
    assert abs(math.remainder(back.theta - b.theta, 2 * math.pi)) < 1e-9
    ident = compose(a, inverse(a))
    assert math.hypot(ident.x, ident.y) < 1e-9


def test_transform_points_matches_compose():
    pose = Pose2D(1.0, -2.0, 0.7)
    p = transform_points(pose, np.array([[0.5, 0.25]]))[0]
    q = compose(pose, Pose2D(0.5, 0.25, 0.0))
    assert p == pytest.approx([q.x, q.y])
