"""The ``[localisation]`` config section, owned by :mod:`fetchd.localisation` (imports nothing heavy).

Kept apart from the numerics so the schema (validation, ``fetchd config-defaults``,
the README table) is complete without importing gtsam or OpenCV. Lengths in
metres, angles in degrees where the name says ``_deg``.
"""

from __future__ import annotations

from ..config import Field, boolean, integer, number, register_section

SECTION = "localisation"
FIELDS: dict[str, Field] = {
    "enabled": Field(True, boolean, "correct the odometry pose by scan matching and a pose graph; false: odometry only "
                     "(the map <- odom correction stays identity, for A/B comparisons)"),
    # -- keyframes
    "keyframe_distance": Field(0.25, number(0.01, 10.0), "a new keyframe once the robot has driven this far (m) since the last"),
    "keyframe_angle_deg": Field(15.0, number(0.5, 180.0), "... or turned this far since the last"),
    "keyframe_voxel": Field(0.05, number(0.005, 1.0), "a keyframe's scan points are thinned to one (their mean) per square of this side, m"),
    "max_scan_points": Field(400, integer(10, 100_000), "a keyframe keeps at most this many points (evenly subsampled after thinning)"),
    "min_points": Field(20, integer(3, 100_000), "a scan with fewer points (open floor, nothing in view) is not matched: odometry only"),
    # -- the likelihood field
    "field_resolution": Field(0.05, number(0.005, 0.5), "cell size of the likelihood field scans are matched against, m"),
    "field_sigma": Field(0.10, number(0.005, 2.0), "likelihood of a point is exp(-d^2 / 2 sigma^2), d its distance to the nearest map point, m"),
    "field_margin": Field(1.0, number(0.0, 10.0), "the field extends this far past the map points' bounding box, m"),
    "submap_keyframes": Field(20, integer(1, 1000), "scans are matched against the union of this many most recent keyframes"),
    "submap_near_keyframes": Field(40, integer(0, 1000), "... plus at most this many older keyframes (nearest first) within "
                                   "submap_radius of the predicted pose, so a revisit matches the map already drawn (0: recent only)"),
    "submap_radius": Field(3.0, number(0.0, 50.0), "how near (m) an older keyframe must be to join the submap"),
    # -- the correlative search and its acceptance
    "search_xy": Field(0.4, number(0.0, 5.0), "the search window around the odometry prediction: +/- this in x and y, m"),
    "search_theta_deg": Field(15.0, number(0.0, 180.0), "... and +/- this in heading"),
    "search_levels": Field(3, integer(1, 8), "branch-and-bound levels (each coarser level doubles the node's side over the field max-pooled ahead); 1: score every pose"),
    "min_score": Field(0.45, number(0.0, 1.0), "a match is accepted only with at least this mean likelihood of its points"),
    "inlier_distance": Field(0.10, number(0.001, 2.0), "a scan point this near a map point after matching is an inlier, m"),
    "min_inlier_fraction": Field(0.55, number(0.0, 1.0), "... and at least this fraction of inliers"),
    "min_constraint": Field(0.03, number(0.0, 10.0), "degeneracy guard: the smallest eigenvalue of the match's information per inlier "
                            "(heading scaled by the scan's range) must reach this; a single straight wall or a corridor gives ~0"),
    "ambiguity_margin": Field(0.02, number(0.0, 1.0), "lattice poses away from the best's own peak that score within this of it are "
                              "places the scan fits as well (a slide along a wall, repeated structure): their spread is "
                              "added to the match's covariance, so such a match weighs little against odometry (0: off)"),
    "ambiguity_peak": Field(2, integer(0, 20), "lattice steps (cells, headings) each way around the best that are its own peak, "
                            "left out of the ambiguity (the refinement's information covers the peak's width)"),
    "calibrate_odometry": Field(True, boolean, "learn odometry's systematic error (distance scale, turn scale, heading drift per metre) "
                                "from unambiguous matches and correct each prediction by it; needs ambiguity_margin > 0"),
    "calibration_forgetting": Field(0.995, number(0.5, 1.0), "each keyframe step's weight in the calibration decays by this factor per "
                                    "later step (a bias can change: a load, another floor)"),
    "calibration_prior_steps": Field(8.0, number(0.1, 1e6), "the calibration starts at 'odometry is right', worth this many typical "
                                     "keyframe steps (0.25 m, 15 degrees) of evidence"),
    "match_gate": Field(4.0, number(0.5, 1000.0), "a match is used only within this many standard deviations of the odometry "
                        "prediction (odometry edge noise plus the match floors below): no jumps while turning in place"),
    "slip_overlap": Field(0.85, number(0.0, 1.0), "wheel slip: a new keyframe's scan lying on the last one's (robot frame) for at least "
                          "this fraction of its points, within slip_distance, means the robot stood still while its "
                          "wheels turned; the navigator then backs away as from a stall (0: off)"),
    "slip_margin": Field(0.3, number(0.0, 1.0), "... and that fraction beats the overlap where the wheels put the robot by this "
                         "(along a corridor both are high: no verdict)"),
    "slip_distance": Field(0.03, number(0.001, 0.5), "... a point within this of the last scan's overlaps it, m"),
    "match_sigma_xy": Field(0.02, number(0.0, 5.0), "floor added to a match's position standard deviation in the pose graph, m"),
    "match_sigma_theta_deg": Field(1.0, number(0.0, 90.0), "floor added to a match's heading standard deviation in the pose graph "
                                   "(the sim's keyframe matches, replayed against truth, err by up to about 1 degree)"),
    # -- odometry edges
    "odom_sigma_xy": Field(0.01, number(0.0001, 5.0), "odometry edge position standard deviation, constant part, m"),
    "odom_sigma_xy_per_m": Field(0.05, number(0.0, 5.0), "... plus this per metre driven"),
    "odom_sigma_theta_deg": Field(0.5, number(0.001, 90.0), "odometry edge heading standard deviation, constant part"),
    "odom_sigma_theta_deg_per_m": Field(3.0, number(0.0, 90.0), "... plus this per metre driven"),
    "odom_sigma_theta_per_rad": Field(0.05, number(0.0, 5.0), "... plus this fraction of the angle turned"),
    # -- loop closure
    "loop_radius": Field(1.5, number(0.0, 50.0), "a keyframe this near (m, by the current estimate) an old one tries a loop closure"),
    "loop_min_separation": Field(40, integer(1, 100_000), "... old meaning at least this many keyframes back (and outside the submap)"),
    "loop_submap_radius": Field(2.5, number(0.1, 50.0), "the loop closure matches against old keyframes within this of the nearest old one, m"),
    "loop_search_xy": Field(1.0, number(0.0, 10.0), "loop closure search window, +/- m"),
    "loop_search_theta_deg": Field(20.0, number(0.0, 180.0), "loop closure search window, +/- degrees"),
    "loop_search_levels": Field(4, integer(1, 8), "coarse-to-fine levels of the loop closure search"),
    "loop_min_score": Field(0.6, number(0.0, 1.0), "a loop closure is accepted only with at least this mean likelihood"),
    "loop_min_inlier_fraction": Field(0.7, number(0.0, 1.0), "... and at least this fraction of inliers"),
    "loop_cooldown": Field(5, integer(0, 100_000), "keyframes between loop closure attempts (each costs a wider search)"),
    "loop_iterations": Field(4, integer(1, 100), "optimiser iterations after a loop closure edge is added"),
}

register_section(SECTION, FIELDS, __name__)
