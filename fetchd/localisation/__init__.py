"""Localisation against the map: scan matching, keyframes and a pose graph.

Wheel odometry drifts; a grid integrated at the odometry pose draws every wall
twice after tens of metres. This package corrects the pose as the robot goes:
a virtual laser scan from the depth band is matched against a likelihood field
of the recent keyframes, keyframes and their matches form a pose graph
(optimised with gtsam), and a loop closure re-optimises the graph so the
navigator can re-render its grid from the corrected keyframes. The result is
the map <- odom correction every consumer of poses applies.
"""
