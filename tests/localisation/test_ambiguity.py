"""A scan match that fits as well elsewhere says so, and then weighs little against odometry.

Why these tests: with near-perfect odometry the localiser added error of its own (sim, knobs
off: corrected-pose ATE 0.117 m against odometry's 0.005 m; synthetic drives with exact
odometry, 0.13-0.20 m). One keyframe match in ten was 4 cm to 0.35 m or up to 7 degrees off,
while the refinement's information claimed millimetres: the scan fitted another place (a
slide along a wall, a post further along a row, the spin in place's first, half-seen views)
within 0.01-0.03 of the true one's score. The search's score landscape shows it; the
refinement's curvature at the peak cannot.
"""

import math

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.localisation import correlative
from fetchd.localisation.likelihood import LikelihoodField
from fetchd.localisation.localiser import CALIBRATION_MAX_SPREAD_THETA, CALIBRATION_MAX_SPREAD_XY, Localiser
from fetchd.localisation.matcher import MatchConfig, match_scan
from fetchd.localisation.se2 import transform_points

from .synthetic import ate, drive, furnished_room, room, scan, square_path

CFG = MatchConfig.of({})


def _field(segments, places, rng):
    points = [transform_points(p, scan(segments, p, 360.0, 720, rng=rng)) for p in places]
    return LikelihoodField.from_points(np.concatenate(points))


def test_a_row_of_identical_posts_is_ambiguous_along_the_row():
    """Posts every 0.3 m along a wall, seen from 1 m: moved by one post the scan fits just as well.
    The match must report the spread along the row (x), and hardly any across it (y)."""
    posts = [(0.3 * k, 1.0, 0.08, 0.08) for k in range(-8, 9)]
    segs = room(-4.0, -3.0, 4.0, 1.5, boxes=posts)
    rng = np.random.default_rng(4)
    field = _field(segs, [Pose2D(x, 0.0, 0.0) for x in (-2.0, 0.0, 2.0)], rng)
    truth = Pose2D(0.0, 0.0, math.pi / 2)
    pts = scan(segs, truth, 50.0, 160, max_range=1.4, rng=rng)
    m = match_scan(field, pts, truth, CFG)
    sd = np.sqrt(np.diag(m.ambiguity))
    assert sd[0] > 0.1, sd
    assert sd[1] < 0.05, sd


def test_a_furnished_corner_fits_in_one_place_only():
    """A scan full of corners at different ranges: next to nothing else within the margin, so the
    match is one the odometry calibration may learn from."""
    segs = furnished_room()
    rng = np.random.default_rng(2)
    field = _field(segs, (Pose2D(0.5, 0.5, 0.0), Pose2D(3.0, 3.0, 1.0)), rng)
    truth = Pose2D(1.5, 1.0, 0.3)
    pts = scan(segs, truth, 70.0, 160, rng=rng)
    m = match_scan(field, pts, Pose2D(1.6, 0.95, 0.35), CFG)
    assert m.ok, m.reason
    assert math.hypot(m.pose.x - truth.x, m.pose.y - truth.y) < 0.02
    sd = np.sqrt(np.diag(m.ambiguity))
    assert math.hypot(sd[0], sd[1]) < CALIBRATION_MAX_SPREAD_XY and sd[2] < CALIBRATION_MAX_SPREAD_THETA, sd


def test_the_ambiguity_can_be_switched_off():
    segs = furnished_room()
    rng = np.random.default_rng(2)
    field = _field(segs, (Pose2D(0.5, 0.5, 0.0),), rng)
    pts = scan(segs, Pose2D(1.5, 1.0, 0.3), 70.0, 160, rng=rng)
    off = match_scan(field, pts, Pose2D(1.5, 1.0, 0.3), MatchConfig.of({"ambiguity_margin": 0.0}))
    assert not off.ambiguity.any()


def test_the_landscape_is_the_exhaustive_search_s_score_surface():
    """Its maximum is the pose and score the exhaustive search finds."""
    rng = np.random.default_rng(5)
    bounds = rng.random((1, 40 * 40)).astype(np.float32)
    base = rng.integers(5 * 40 + 5, 34 * 40 - 6, size=(3, 25)).astype(np.int64)
    surface = correlative.landscape(bounds, 40, base, 4)
    key, score, _ = correlative.exhaustive(bounds, 40, base, 4)
    a, i, j = correlative.unravel(key, 4)
    assert surface.shape == (3, 9, 9)
    assert surface[a, i + 4, j + 4] == pytest.approx(score) == pytest.approx(surface.max())


@pytest.mark.parametrize("seed", [1, 2, 3, 7])
def test_with_perfect_odometry_the_corrected_pose_stays_near_it(seed):
    """One lap of the square (a spin in place first) with odometry exactly right: the localiser must
    not add much error of its own. Before: 0.105, 0.090, 0.286 and 0.328 m RMSE for these seeds."""
    truth = square_path(laps=1)
    loc = Localiser({}, truth[0])
    _, online = drive(loc, truth, list(truth), furnished_room(), fov_deg=70.0, rays=160, seed=seed)
    rmse, _ = ate(online, truth)
    assert rmse < 0.08, rmse
