"""The pose graph reads gtsam's estimate in one call and keeps the Pose2D of every node that did not move."""

import math

import numpy as np

from fetchd.drivers.types import Pose2D
from fetchd.localisation.pose_graph import PoseGraph, from_gtsam

ODOM = (0.02, 0.02, math.radians(1.0))


def chain(n: int) -> PoseGraph:
    g = PoseGraph()
    g.add_node(0, Pose2D())
    g.add_prior(0, Pose2D(), (1e-3, 1e-3, 1e-4))
    for k in range(1, n):
        g.add_node(k, Pose2D(0.5 * k + 0.01, 0.0, 0.0))
        g.add_between(k - 1, k, Pose2D(0.5, 0.0, 0.0), ODOM)
    return g


def test_the_estimate_is_gtsams_for_every_node():
    g = chain(6)
    est = g.optimize()
    values = g._isam.calculateEstimate()
    assert est == {k: from_gtsam(values.atPose2(k)) for k in range(6)}
    assert all(g.estimate(k) == est[k] for k in range(6))


def test_nodes_that_did_not_move_keep_their_pose_objects_and_moved_ones_are_new():
    g = chain(30)
    first = g.optimize()
    g.add_node(30, Pose2D(15.0, 0.0, 0.0))
    g.add_between(29, 30, Pose2D(0.5, 0.0, 0.0), ODOM)
    second = g.optimize()
    values = g._isam.calculateEstimate()
    assert second == {k: from_gtsam(values.atPose2(k)) for k in range(31)}
    kept = [k for k in range(30) if second[k] is first[k]]
    moved = [k for k in range(30) if second[k] != first[k]]
    assert kept and all(second[k] is not first[k] for k in moved)
    # a loop edge pulling the end back moves (nearly) every node, and each is read anew
    g.add_between(0, 30, Pose2D(14.0, 0.0, 0.0), (0.01, 0.01, 0.01))
    third = g.optimize(iterations=3)
    values = g._isam.calculateEstimate()
    assert third == {k: from_gtsam(values.atPose2(k)) for k in range(31)}
    assert sum(third[k] != second[k] for k in range(31)) > 25
    assert np.isclose(third[30].x, 14.0, atol=0.05)
