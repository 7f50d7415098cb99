"""Scan matching on a synthetic furnished room: a known offset recovered, degenerate and weak scans refused."""

import math

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.localisation.likelihood import LikelihoodField
from fetchd.localisation.matcher import MatchConfig, match_scan
from fetchd.localisation.se2 import transform_points

from .synthetic import furnished_room, pose_error, room, scan

CFG = MatchConfig.of({})
OFFSET = Pose2D(0.3, -0.2, math.radians(10.0))


@pytest.fixture(scope="module")
def field():
    """The room as a map: 360° scans from three places, in the map frame."""
    rng = np.random.default_rng(1)
    segs = furnished_room()
    points = [transform_points(p, scan(segs, p, 360.0, 720, rng=rng))
              for p in (Pose2D(0.5, 0.5, 0.0), Pose2D(3.0, 3.0, 1.0), Pose2D(3.0, 0.5, 2.0))]
    return LikelihoodField.from_points(np.concatenate(points))


def offset_prior(truth: Pose2D) -> Pose2D:
    return Pose2D(truth.x + OFFSET.x, truth.y + OFFSET.y, truth.theta + OFFSET.theta)


@pytest.mark.parametrize("fov", [55.0, 70.0, 80.0])
@pytest.mark.parametrize("truth", [Pose2D(1.5, 1.0, 0.3), Pose2D(2.5, 3.5, -2.5), Pose2D(2.0, 0.5, -2.5)],
                         ids=["facing-box", "facing-corner", "facing-boxes-by-a-wall"])
def test_a_narrow_scan_recovers_a_known_offset(field, fov, truth):
    pts = scan(furnished_room(), truth, fov, 160, rng=np.random.default_rng(2))
    m = match_scan(field, pts, offset_prior(truth), CFG)
    dist, dth = pose_error(m.pose, truth)
    assert m.ok, m.reason
    assert dist < 0.03 and math.degrees(dth) < 1.0, (dist, math.degrees(dth))
    assert m.score > 0.7 and m.inlier_fraction > 0.8
    assert m.covariance.shape == (3, 3) and np.all(np.linalg.eigvalsh(m.covariance) > 0)


@pytest.mark.parametrize("truth", [Pose2D(1.5, 1.0, 0.3), Pose2D(3.0, 2.5, 2.0), Pose2D(0.5, 3.5, -1.2)])
def test_a_360_scan_recovers_a_known_offset(field, truth):
    pts = scan(furnished_room(), truth, 360.0, 400, rng=np.random.default_rng(3))
    m = match_scan(field, pts, offset_prior(truth), CFG)
    dist, dth = pose_error(m.pose, truth)
    assert m.ok, m.reason
    assert dist < 0.03 and math.degrees(dth) < 1.0, (dist, math.degrees(dth))


def test_without_the_search_the_refinement_alone_does_not_recover_the_offset(field):
    """The correlative search is what reaches 0.3 m away: a zero window leaves the match wrong."""
    truth = Pose2D(1.5, 1.0, 0.3)
    pts = scan(furnished_room(), truth, 70.0, 160, rng=np.random.default_rng(2))
    no_search = MatchConfig(**{**CFG.__dict__, "search_xy": 0.0, "search_theta": 0.0})
    m = match_scan(field, pts, offset_prior(truth), no_search)
    assert pose_error(m.pose, truth)[0] > 0.1


def test_a_single_straight_wall_is_degenerate_along_itself():
    wall = np.array([[-1.0, 2.0, 6.0, 2.0]])
    seen_from = Pose2D(2.0, 0.0, math.pi / 2)
    f = LikelihoodField.from_points(transform_points(seen_from, scan(wall, seen_from, 80.0, 200)))
    truth = Pose2D(2.5, 0.2, math.pi / 2)
    m = match_scan(f, scan(wall, truth, 70.0, 160, rng=np.random.default_rng(4)),
                   Pose2D(2.6, 0.25, math.pi / 2 + 0.05), CFG)
    assert not m.ok and m.partial and m.reason.startswith("degenerate"), m.reason
    # unknown along the wall (x), known across it (y) and in heading
    assert math.sqrt(m.covariance[0, 0]) > 0.3
    assert math.sqrt(m.covariance[1, 1]) < 0.02 and math.sqrt(m.covariance[2, 2]) < math.radians(1.0)
    assert abs(m.pose.y - truth.y) < 0.02 and abs(m.pose.theta - truth.theta) < math.radians(1.0)


def test_a_corridor_is_degenerate_along_its_length():
    corridor = room(-5.0, 0.0, 5.0, 1.2)
    truth = Pose2D(0.0, 0.6, 0.0)
    f = LikelihoodField.from_points(transform_points(truth, scan(corridor, truth, 360.0, 720, max_range=3.0)))
    m = match_scan(f, scan(corridor, Pose2D(0.3, 0.6, 0.0), 360.0, 400, max_range=3.0),
                   Pose2D(0.4, 0.6, 0.02), CFG)
    assert not m.ok and m.partial, m.reason
    assert math.sqrt(m.covariance[0, 0]) > 0.3 and math.sqrt(m.covariance[1, 1]) < 0.02


def test_a_scan_of_somewhere_else_is_refused(field):
    elsewhere = room(0.0, 0.0, 2.0, 9.0, boxes=[(1.0, 4.0, 0.3, 2.0)])
    truth = Pose2D(1.0, 1.0, 1.2)
    m = match_scan(field, scan(elsewhere, truth, 70.0, 160), truth, CFG)
    assert not m.ok and not m.partial
    assert m.reason.startswith(("weak", "few inliers", "at the edge")), m.reason


@pytest.mark.parametrize("points", [np.zeros((0, 2)), np.zeros(0), np.array([[3.0, 0.0]] * 5)])
def test_too_few_points_is_no_match(field, points):
    prior = Pose2D(1.0, 1.0, 0.0)
    m = match_scan(field, points, prior, CFG)
    assert not m.ok and m.pose == prior and m.reason.startswith("too few points")


@pytest.mark.parametrize("points, message", [
    (np.zeros((10, 3)), "must be an \\(N, 2\\) array"),
    (np.full((30, 2), np.nan), "must be finite"),
])
def test_bad_points_are_a_clear_error(field, points, message):
    with pytest.raises(ValueError, match=message):
        match_scan(field, points, Pose2D(), CFG)


def test_a_non_finite_prior_is_a_clear_error(field):
    with pytest.raises(ValueError, match="prior must be finite"):
        match_scan(field, np.ones((30, 2)), Pose2D(math.nan, 0.0, 0.0), CFG)


def test_match_config_comes_from_the_localisation_section():
    cfg = MatchConfig.of({"search_xy": 0.2, "search_theta_deg": 5.0})
    assert cfg.search_xy == 0.2 and cfg.search_theta == pytest.approx(math.radians(5.0))
    loop = MatchConfig.loop({"loop_search_xy": 1.5})
    assert loop.search_xy == 1.5 and loop.min_score == MatchConfig.loop({}).min_score


@pytest.mark.parametrize("spring", [True, False])
def test_a_spin_at_a_lone_wall_keeps_its_heading(spring, monkeypatch):
    """Random world 14, knobs off, exact odometry: the second keyframe of the first spin in place
    saw only a wall, a stretch of it new to the first view, and the match came out 2 degrees short
    of the turn. The likelihood score rewards the new stretch pulled towards the end of the old
    one; the refinement finds the heading but slides along the wall, past the cells it may move,
    and the search's biased pose was kept. Tied to its start along the wall only (the direction
    the points leave free), it keeps the heading the wall gives."""
    import fetchd.localisation.matcher as matcher
    if not spring:
        monkeypatch.setattr(matcher, "_weak_spring", lambda *a: np.zeros((0, 3)))
    wall = np.array([[1.55, -3.0, 1.10, 3.0]])                   # one wall, 1.5 m ahead, a little slanted
    first, turned = Pose2D(0.0, 0.0, 0.0), Pose2D(0.0, 0.0, math.radians(21.0))
    errors = []
    for seed in range(1, 5):
        rng = np.random.default_rng(seed)
        f = LikelihoodField.from_points(transform_points(first, scan(wall, first, 60.0, 120, rng=rng)))
        m = match_scan(f, scan(wall, turned, 60.0, 120, rng=rng), turned, CFG)   # exact odometry
        assert m.partial and m.reason.startswith("degenerate"), m.reason
        errors.append(abs(math.degrees(m.pose.theta - turned.theta)))
    if spring:
        assert max(errors) < 1.0, errors
    else:
        assert max(errors) > 2.0, f"the bias this test is about did not show: {errors}"
