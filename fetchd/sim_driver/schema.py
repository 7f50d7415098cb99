"""The ``[sim]`` config section, owned by the simulator driver.

Kept apart from the rest of :mod:`fetchd.sim_driver` and free of pybullet, so
the config schema (validation, ``fetchd config-defaults``, the README table)
is complete on a machine without the ``sim`` extra. :mod:`.params` gives the
values names and types for the simulator.
"""

from __future__ import annotations

from ..config import Field, boolean, int_list, integer, number, one_of, register_section
from .world_spec import TARGET_CLASSES, WORLDS   # plain data: no pybullet

#: ``sim.renderer`` choices (:mod:`.render_backend` implements them; kept here free of pybullet)
RENDERERS = ("tiny", "egl")

SECTION = "sim"
FIELDS: dict[str, Field] = {
    "world": Field("home-1", one_of(*WORLDS), "simulated world: the fixed 'home-1', a home generated from sim.seed ('random'), or a grasp benchmark trial ('grasp-trial', see sim.trial_*)"),
    "seed": Field(1, integer(0, 2**31 - 1), "seed of the random world and of every sim fault's random draws"),
    "realtime": Field(False, boolean, "pace the simulation to the wall clock (default: as fast as the CPU allows)"),
    "gui": Field(False, boolean, "open pybullet's GUI window (needs a display)"),
    "physics_hz": Field(240.0, number(60.0, 2000.0), "physics step rate; the sim clock advances in steps of 1/physics_hz. A loop tick waits for the first step at or after its deadline, so a rate that is not a multiple of control.rate_hz jitters the loop's period (240 Hz at 50 Hz: four 20.83 ms periods then one 16.67 ms, 50 Hz on average); 250 gives exact 20 ms ticks but changes the friction grasps tuned at 240 (bench/sim_speed.py)"),
    "renderer": Field("tiny", one_of(*RENDERERS), "camera renderer: pybullet's 'tiny' CPU renderer, or 'egl', pybullet's EGL plugin (headless on Mesa's llvmpipe, needs libegl1 and libgl1-mesa-dri): several times faster at 640x480 (bench/sim_speed.py), same geometry and depth, different shading (OpenGL lighting with highlights, lavender sky), so detector recall differs"),
    "camera_rate_hz": Field(5.0, number(0.1, 60.0), "camera frame rate in sim time"),
    "camera_width": Field(640, integer(32, 1280), "camera image width, px (fx scales with it: 614 px at 640)"),
    "camera_height": Field(480, integer(24, 960), "camera image height, px"),
    "depth_noise_std": Field(0.0, number(0.0, 0.5), "fault: depth noise std in metres at 1 m, growing with range squared"),
    "misregistration_px": Field(0, integer(-64, 64), "fault: depth shifted this many pixels right of colour"),
    "camera_latency_ms": Field(0.0, number(0.0, 2000.0), "fault: frames delivered this long after capture (stamps stay truthful)"),
    "odom_scale_error": Field(0.0, number(-0.5, 0.5), "fault: odometry distance scale error (0.02 reads 2% long)"),
    "odom_heading_drift_deg_per_m": Field(0.0, number(-45.0, 45.0), "fault: odometry heading drift, degrees per metre driven"),
    "wheel_slip": Field(0.0, number(0.0, 0.9), "fault: fraction of time each wheel loses traction (random, seeded)"),
    "drop_frame_prob": Field(0.0, number(0.0, 0.95), "fault: probability that a camera frame is dropped"),
    "tag_ids": Field([0], int_list(), "AprilTag tag36h11 ids of the bins placed in the world (one bin each; grasp trials have none)"),
    "trial_class": Field("banana", one_of(*TARGET_CLASSES), "grasp-trial world: the class of the object to grasp"),
    "trial_surface": Field("any", one_of("any", "floor", "table"), "grasp-trial world: the object on the floor, on a 0.25-0.35 m table, or either from sim.seed (a bottle: floor only)"),
    "trial_clutter": Field("any", one_of("any", "yes", "no"), "grasp-trial world: one or two things 1-10 cm from the object, none, or either from sim.seed"),}

register_section(SECTION, FIELDS, __name__)
