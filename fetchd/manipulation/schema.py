"""The ``[manipulation]`` config section: the grasp job's numbers and the planner's main knobs.

Kept in a module of its own, importing only :mod:`fetchd.config`, so the schema
(validation, ``fetchd config-defaults``, the README table) is complete without
importing numpy-heavy planning code. The planner keys carry
:class:`~fetchd.manipulation.params.GraspSettings`'s field names and defaults
(:func:`fetchd.manipulation.settings.grasp_settings` builds one from the
section); the planner's finer knobs stay in that dataclass, where their
comments explain them.

Lengths in metres, times in seconds of the daemon's clock (sim time in the
simulator), angles in radians unless the name says ``_deg``.
"""

from __future__ import annotations

from ..config import Field, boolean, integer, number, register_section

SECTION = "manipulation"
FIELDS: dict[str, Field] = {
    # -- the job
    "max_attempts": Field(3, integer(1, 10), "grasp attempts (re-open, re-detect, re-plan at the next-best yaw) before a grasp fails"),
    "max_repositions": Field(3, integer(0, 10), "base moves (turn, creep) to bring an out-of-reach object into the arm's workspace, per attempt"),
    "pregrasp_height": Field(0.10, number(0.02, 0.3), "the arm first goes this far above the grasp point, then descends in a straight line"),
    "lift_height": Field(0.10, number(0.02, 0.3), "straight lift after closing"),
    "descent_steps": Field(8, integer(1, 50), "IK waypoints on the straight descent and lift"),
    "open_margin": Field(0.01, number(0.0, 0.05), "the gripper opens to the planned opening plus this (capped at its range)"),
    "squeeze": Field(0.012, number(0.0, 0.05), "the gripper closes to the object's width minus this (capped at its range)"),
    "joint_tolerance": Field(0.03, number(0.001, 0.5), "rad: a joint this near its waypoint has reached it"),
    "aperture_tolerance": Field(0.003, number(0.0005, 0.02), "m: an aperture this near its target has reached it"),
    "settle_time": Field(0.4, number(0.0, 5.0), "a gripper (or arm) whose reading moved less than the tolerance for this long has stopped"),
    "move_timeout": Field(8.0, number(0.5, 60.0), "each arm or gripper move must arrive (or stop) within this long, or the job fails"),
    "max_joint_speed": Field(1.0, number(0.0, 20.0), "rad/s: an arm move's setpoint travels to each waypoint no faster than this, the joint that moves most setting the pace (0: the servos' own speed); a fast swing's reaction skids the base on its wheels"),
    "command_duration": Field(0.45, number(0.05, 5.0), "deadline (s) of each arm and base command, renewed every cycle: a stalled job leaves a robot that holds (at most limits.command_timeout for the base)"),
    "look_timeout": Field(6.0, number(0.5, 60.0), "seconds to find and centre the target in the image (tilt sweep) before the grasp fails not_found"),
    "centre_tolerance": Field(0.12, number(0.01, 0.5), "the target is centred when its box centre is within this fraction of the image height of the middle"),
    "head_settle": Field(0.4, number(0.0, 5.0), "after a head move, frames captured sooner than this are not used"),
    "verify_frames": Field(4, integer(1, 20), "detection frames of the gripper the between-the-fingers check may use"),
    "job_timeout": Field(180.0, number(5.0, 3600.0), "a manipulation job that has not ended after this long fails with cause timeout"),
    "carry_height": Field(0.30, number(0.1, 0.6), "the carry pose holds the grasp point this high, as near the body as the arm allows"),
    "drop_height": Field(0.35, number(0.05, 0.8), "a drop into a tag bin opens the gripper with the object's bottom and the finger tips no lower than this above the floor (above the bin's rim)"),
    "place_clearance": Field(0.01, number(0.0, 0.1), "a place lowers the object's bottom to this far above the given surface height"),
    "pictures": Field(True, boolean, "save a picture of each grasp plan (colour crop, cloud from above, yaw and gripper band) beside the map pictures"),
    "save_frames": Field(True, boolean, "with pictures, also save each grasp's RGB-D frame and box (.npz, compressed: 0.03-1 MB) for `fetchd grasp FILE` to plan again"),
    # -- the planner (GraspSettings field names)
    "box_margin": Field(0.10, number(0.0, 1.0), "the detection box grows by this fraction of its size on each side before cropping the depth"),
    "plane_threshold": Field(0.01, number(0.001, 0.1, lo_open=True), "RANSAC support-plane inlier distance"),
    "cluster_eps": Field(0.015, number(0.001, 0.1, lo_open=True), "points nearer than this are one object cluster"),
    "yaw_steps": Field(36, integer(4, 360), "yaws tried over 180 degrees by the min-width sweep"),
    "width_margin": Field(0.01, number(0.0, 0.05), "the planned opening is the object's width plus this"),
    "min_height": Field(0.02, number(0.0, 0.2), "objects rising less than this above their support are refused too_low"),
    "plane_clearance": Field(0.01, number(0.0, 0.05), "the finger tips stay at least this far above the support plane"),
    "reach_margin": Field(0.02, number(0.0, 0.2), "the wrist stays this far inside the arm's full stretch"),
    "max_alternatives": Field(4, integer(0, 20), "next-best grasps kept for re-grasps"),
}

register_section(SECTION, FIELDS, __name__)
