"""The pose graph wrapper on gtsam: a loop edge makes three drifted nodes consistent; bad input refused."""

import math

import numpy as np
import pytest

from fetchd.drivers.types import Pose2D
from fetchd.localisation.pose_graph import PoseGraph
from fetchd.localisation.se2 import between, compose

ODOM = (0.05, 0.05, math.radians(2.0))
TIGHT = (0.01, 0.01, math.radians(0.2))
STEP = Pose2D(1.0, 0.0, math.radians(120.0))    # three steps close an equilateral triangle


def close(a: Pose2D, b: Pose2D, xy: float = 1e-3, th: float = 1e-3) -> bool:
    d = between(a, b)
    return math.hypot(d.x, d.y) < xy and abs(d.theta) < th


def triangle(drift: Pose2D) -> PoseGraph:
    """Nodes 0, 1, 2 by odometry that over-reads each step by ``drift``; node 0 pinned."""
    g = PoseGraph()
    measured = compose(STEP, drift)
    pose = Pose2D()
    g.add_node(0, pose)
    g.add_prior(0, pose, (1e-3, 1e-3, 1e-4))
    for k in (1, 2):
        pose = compose(pose, measured)
        g.add_node(k, pose)
        g.add_between(k - 1, k, measured, ODOM)
    return g


def test_without_a_loop_edge_the_optimum_is_the_odometry():
    g = triangle(Pose2D(0.05, 0.0, math.radians(3.0)))
    est = g.optimize()
    assert close(between(est[0], est[1]), compose(STEP, Pose2D(0.05, 0.0, math.radians(3.0))))


def test_a_loop_edge_pulls_three_drifted_nodes_into_a_consistent_triangle():
    drift = Pose2D(0.05, 0.0, math.radians(3.0))
    g = triangle(drift)
    g.optimize()
    # a tight loop edge: node 0 as seen from node 2 is one more STEP
    g.add_between(2, 0, STEP, TIGHT)
    est = g.optimize(iterations=3)
    # the loop now closes: 2 -> 0 is what the loop edge measured
    assert close(between(est[2], est[0]), STEP, xy=0.01, th=math.radians(0.5))
    # the odometry edges share the correction: each step moved from the drifted reading toward STEP
    for a, b in ((0, 1), (1, 2)):
        step = between(est[a], est[b])
        assert abs(step.theta - STEP.theta) < math.radians(3.0) * 0.8
    assert close(est[0], Pose2D(), xy=1e-3, th=1e-3)       # the prior holds
    assert g.estimate(2) == est[2] and len(g) == 3


def test_a_robust_edge_gives_way_to_a_gross_outlier():
    truth_loop = STEP
    wrong = Pose2D(1.5, 0.8, math.radians(60.0))

    def solve(robust: bool) -> Pose2D:
        g = triangle(Pose2D())
        g.optimize()
        g.add_between(2, 0, wrong, (0.05, 0.05, math.radians(2.0)), robust=robust)
        return between(*(lambda e: (e[2], e[0]))(g.optimize(iterations=5)))

    plain, robust = solve(False), solve(True)
    err = lambda d: math.hypot(d.x - truth_loop.x, d.y - truth_loop.y)
    assert err(robust) < 0.5 * err(plain)


def test_a_full_covariance_edge_is_accepted():
    g = triangle(Pose2D())
    cov = np.diag([0.01, 0.04, 0.001])
    cov[0, 1] = cov[1, 0] = 0.005
    g.add_between(2, 0, STEP, covariance=cov, robust=True)
    est = g.optimize()
    assert close(between(est[2], est[0]), STEP, xy=1e-3, th=1e-3)


@pytest.mark.parametrize("call, message", [
    (lambda g: g.add_node(0, Pose2D()), "already in the pose graph"),
    (lambda g: g.add_node(-1, Pose2D()), "integers >= 0"),
    (lambda g: g.add_node(5, Pose2D(math.nan, 0, 0)), "must be finite"),
    (lambda g: g.add_between(0, 7, Pose2D(), ODOM), "node 7 is not in the pose graph"),
    (lambda g: g.add_between(1, 1, Pose2D(), ODOM), "two different nodes"),
    (lambda g: g.add_between(0, 1, Pose2D(), (0.1, 0.0, 0.1)), "three finite standard deviations > 0"),
    (lambda g: g.add_between(0, 1, Pose2D()), "exactly one"),
    (lambda g: g.add_between(0, 1, Pose2D(), covariance=np.eye(2)), "symmetric 3x3"),
    (lambda g: g.add_between(0, 1, Pose2D(), covariance=-np.eye(3)), "positive definite"),
    (lambda g: g.optimize(0), "iterations must be >= 1"),
])
def test_bad_input_is_a_clear_error(call, message):
    with pytest.raises(ValueError, match=message):
        call(triangle(Pose2D()))


def test_a_node_without_edges_cannot_be_solved():
    g = triangle(Pose2D())
    g.optimize()
    g.add_node(9, Pose2D(5.0, 5.0, 0.0))
    with pytest.raises(ValueError, match="cannot be solved"):
        g.optimize()
